/*
 * board_emulator: runs the real sensor-board and/or motor-board firmware in
 * simavr (ATmega2560 at 16 MHz) with models of what is wired to the boards,
 * so the firmware is tested without hardware.
 *
 *   board_emulator [--sensor ELF] [--motor ELF] [--realtime]
 *
 * - The sensor board's UART0 (the Pi's USB link) is a pseudo-terminal; its
 *   path is printed ("ready ... pty=/dev/pts/N") - use that path, not the
 *   /tmp/simavr-uart0 link simavr also makes, so emulators can run side by side.
 * - With both boards, their UART2s are wired together (the inter-board link).
 *   With one board, its UART2 is captured (every frame printed) and bytes can
 *   be injected into it, to play the missing board.
 * - Models: the RC receiver (3 PWM channels), 11 HC-SR04 sonars answering
 *   their trigger pulses, bumper and buttons; for the motor board a
 *   first-order motor per side with a quadrature encoder.
 * - Unthrottled it runs as fast as the host allows (about 2x real time);
 *   --realtime paces emulated time to the wall clock.
 *
 * Commands on stdin, one per line; each is answered "ok <cycle> <command>"
 * with the emulated cycle at which it took effect, or "error <why>":
 *   rf <ch1_us> <ch2_us> <ch3_us>        pulse widths, 0 = no pulses
 *   sonar <1..11> <metres>|none|dead     none: the sensor's 38 ms "no echo"
 *                                         pulse; dead: no answer at all
 *   switch bumper|green|black 0|1        1 = pressed
 *   inject sensor|motor <uart> <hex>     bytes into a board's UART, at line rate
 *   repeat sensor|motor <uart> <ms> <hex>|off   inject every <ms> of emulated time
 *   motor <K_rev_per_s> <tau_s>          the motor model (both sides)
 *   trace <ms>                           "motor" lines every <ms> (0 = off)
 *   query                                "state" line
 *   quit                                 (also: end of stdin)
 * Events on stdout: "frame <board> <uart> <cycle> <hex>" for every frame a
 * board sends on a captured or wired UART2 (cycle = its last byte),
 * "rx sensor 0 <cycle> <hex>" for every frame the sensor board receives from the Pi,
 * "motor <cycle> <left rev/s> <right rev/s> <left duty> <right duty>".
 * Cycles count at 16 MHz from reset. Anything else on stdout can be ignored.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <poll.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "avr_extint.h"
#include "avr_ioport.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_cycle_timers.h"
#include "sim_elf.h"
#include "uart_pty.h"

#define FREQUENCY 16000000u
#define CYCLES_PER_US (FREQUENCY / 1000000u)
#define SLICE_CYCLES 800u                 /* 50 us: the two boards' lockstep */
#define POLL_CYCLES (FREQUENCY / 1000u)   /* stdin and pacing every 1 ms */
#define BYTE_CYCLES (FREQUENCY / 11520u)  /* 10 bits at 115200 baud */
#define INJECT_CAPACITY 4096

/* ATmega2560 data-memory addresses (datasheet, register summary). */
#define REG_TCCR4A 0xA0
#define REG_ICR4L 0xA6
#define REG_OCR4AL 0xA8
#define REG_OCR4BL 0xAA
#define REG_PORTH 0x102
#define BIT_COM4A1 7
#define BIT_COM4B1 5

typedef struct {
  uint8_t bytes[INJECT_CAPACITY];
  size_t head, tail;
  int pumping;
  uint8_t repeat[512];
  size_t repeat_len;
  avr_cycle_count_t repeat_period;
} injector_t;

struct board;

typedef struct {
  struct board *board;
  int uart;
} uart_ref_t;

typedef struct {
  uint8_t bytes[1024];
  size_t length;
} frame_buffer_t;

typedef struct board {
  const char *name;
  avr_t *avr;
  frame_buffer_t tx[4], rx[4];
  injector_t inject[4];
  uart_ref_t refs[4];
  int injectable[4];
} board_t;

static board_t sensor, motor;
static board_t *boards[2];
static int board_count = 0;
static uart_pty_t pty;
static char pty_path[128] = "-";

/* ------------------------------------------------------------------------ */
/* helpers                                                                  */

static avr_cycle_count_t now_cycles(void) { return boards[0]->avr->cycle; }

static avr_irq_t *pin_irq(avr_t *avr, char port, int pin) {
  return avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(port), pin);
}

static void set_pin(avr_t *avr, char port, int pin, int level) { avr_raise_irq(pin_irq(avr, port, pin), level ? 1 : 0); }

static void simavr_logger(avr_t *avr, const int level, const char *format, va_list ap) {
  (void)avr;
  if (level > LOG_WARNING) return;
  fputs("simavr: ", stderr);
  vfprintf(stderr, format, ap);
}

static int parse_hex(const char *text, uint8_t *out, size_t capacity, size_t *length) {
  size_t n = strlen(text);
  if (n % 2 || n / 2 > capacity) return -1;
  for (size_t i = 0; i < n / 2; ++i) {
    unsigned v;
    if (sscanf(text + 2 * i, "%2x", &v) != 1) return -1;
    out[i] = (uint8_t)v;
  }
  *length = n / 2;
  return 0;
}

/* ------------------------------------------------------------------------ */
/* UART capture and injection                                               */

/* Collect a UART's bytes into frames and print each one when its 0x00
 * delimiter passes, stamped with the board's cycle counter. */
static void collect(const char *kind, uart_ref_t *ref, frame_buffer_t *buffer, uint32_t value) {
  board_t *b = ref->board;
  if (buffer->length < sizeof buffer->bytes) buffer->bytes[buffer->length++] = (uint8_t)value;
  if (value != 0) return;
  printf("%s %s %d %llu ", kind, b->name, ref->uart, (unsigned long long)b->avr->cycle);
  for (size_t i = 0; i < buffer->length; ++i) printf("%02x", buffer->bytes[i]);
  printf("\n");
  buffer->length = 0;
}

static void uart_output_hook(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq;
  uart_ref_t *ref = param;
  collect("frame", ref, &ref->board->tx[ref->uart], value);
}

/* Bytes entering the board's receiver (from the pty or injected): their
 * cycle is when they reach simavr's receive FIFO, at most a few byte times
 * before the firmware reads them. */
static void uart_input_hook(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq;
  uart_ref_t *ref = param;
  collect("rx", ref, &ref->board->rx[ref->uart], value);
}

static avr_cycle_count_t inject_pump(avr_t *avr, avr_cycle_count_t when, void *param) {
  uart_ref_t *ref = param;
  injector_t *q = &ref->board->inject[ref->uart];
  if (q->head == q->tail) {
    q->pumping = 0;
    return 0;
  }
  avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0' + ref->uart), UART_IRQ_INPUT), q->bytes[q->tail]);
  q->tail = (q->tail + 1) % INJECT_CAPACITY;
  return when + BYTE_CYCLES;
}

static int inject(board_t *b, int uart, const uint8_t *bytes, size_t length) {
  injector_t *q = &b->inject[uart];
  for (size_t i = 0; i < length; ++i) {
    size_t next = (q->head + 1) % INJECT_CAPACITY;
    if (next == q->tail) return -1;
    q->bytes[q->head] = bytes[i];
    q->head = next;
  }
  if (!q->pumping) {
    q->pumping = 1;
    avr_cycle_timer_register(b->avr, 1, inject_pump, &b->refs[uart]);
  }
  return 0;
}

static avr_cycle_count_t repeat_timer(avr_t *avr, avr_cycle_count_t when, void *param) {
  (void)avr;
  uart_ref_t *ref = param;
  injector_t *q = &ref->board->inject[ref->uart];
  if (!q->repeat_len) return 0;
  inject(ref->board, ref->uart, q->repeat, q->repeat_len);
  return when + q->repeat_period;
}

static void quiet_uart(avr_t *avr, int uart) {
  uint32_t flags = 0;
  avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0' + uart), &flags);
  flags &= ~(uint32_t)(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
  avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0' + uart), &flags);
}

static void capture_uart(board_t *b, int uart) {
  avr_irq_register_notify(avr_io_getirq(b->avr, AVR_IOCTL_UART_GETIRQ('0' + uart), UART_IRQ_OUTPUT), uart_output_hook,
                          &b->refs[uart]);
}

/* ------------------------------------------------------------------------ */
/* sensor board: RC receiver                                                */

static const struct {
  char port;
  int pin;
} rc_pins[3] = {{'E', 4}, {'E', 5}, {'D', 3}};
static unsigned rc_width_us[3];
static unsigned rc_latched_us[3];
#define RC_FRAME_US 20000u
#define RC_SPACING_US 2500u

static avr_cycle_count_t rc_fall(avr_t *avr, avr_cycle_count_t when, void *param) {
  int ch = (int)(intptr_t)param;
  set_pin(avr, rc_pins[ch].port, rc_pins[ch].pin, 0);
  (void)when;
  return 0;
}

static avr_cycle_count_t rc_rise(avr_t *avr, avr_cycle_count_t when, void *param) {
  int ch = (int)(intptr_t)param;
  if (rc_latched_us[ch]) {
    set_pin(avr, rc_pins[ch].port, rc_pins[ch].pin, 1);
    avr_cycle_timer_register(avr, (avr_cycle_count_t)rc_latched_us[ch] * CYCLES_PER_US, rc_fall, param);
  }
  (void)when;
  return 0;
}

/* A receiver latches the stick positions once per frame and sends the
 * channels one after the other. */
static avr_cycle_count_t rc_frame(avr_t *avr, avr_cycle_count_t when, void *param) {
  (void)param;
  for (int ch = 0; ch < 3; ++ch) {
    rc_latched_us[ch] = rc_width_us[ch];
    avr_cycle_timer_register(avr, 1 + (avr_cycle_count_t)ch * RC_SPACING_US * CYCLES_PER_US, rc_rise,
                             (void *)(intptr_t)ch);
  }
  return when + (avr_cycle_count_t)RC_FRAME_US * CYCLES_PER_US;
}

/* ------------------------------------------------------------------------ */
/* sensor board: sonars                                                     */

#define SONAR_COUNT 11
#define SONAR_BURST_US 460u     /* trigger fall to echo rise (HC-SR04: 8 cycles of 40 kHz) */
#define SONAR_NO_ECHO_US 38000u /* what an HC-SR04 returns when nothing answers */
static const struct {
  char trig_port;
  int trig_pin;
  char echo_port;
  int echo_pin;
} sonar_pins[SONAR_COUNT] = {
    {'A', 0, 'B', 0}, {'A', 1, 'B', 1}, {'A', 2, 'B', 2}, {'A', 3, 'B', 3}, {'A', 4, 'B', 4}, {'A', 5, 'B', 5},
    {'A', 6, 'B', 6}, {'A', 7, 'B', 7}, {'C', 7, 'D', 0}, {'C', 6, 'D', 1}, {'C', 5, 'D', 2},
};
static double sonar_metres[SONAR_COUNT];  /* < 0: none, NAN: dead */
static int sonar_trig_level[SONAR_COUNT];
static avr_cycle_count_t sonar_trig_rise[SONAR_COUNT];
static int sonar_busy[SONAR_COUNT];
static unsigned long sonar_pings[SONAR_COUNT];

static avr_cycle_count_t sonar_echo_end(avr_t *avr, avr_cycle_count_t when, void *param) {
  int k = (int)(intptr_t)param;
  set_pin(avr, sonar_pins[k].echo_port, sonar_pins[k].echo_pin, 0);
  sonar_busy[k] = 0;
  (void)when;
  return 0;
}

static avr_cycle_count_t sonar_echo_start(avr_t *avr, avr_cycle_count_t when, void *param) {
  int k = (int)(intptr_t)param;
  double metres = sonar_metres[k];
  double width_us = metres < 0 ? SONAR_NO_ECHO_US : 2.0 * metres / 343.0 * 1e6;
  set_pin(avr, sonar_pins[k].echo_port, sonar_pins[k].echo_pin, 1);
  avr_cycle_timer_register(avr, (avr_cycle_count_t)llround(width_us * CYCLES_PER_US), sonar_echo_end, param);
  (void)when;
  return 0;
}

static void sonar_trigger_hook(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq;
  int k = (int)(intptr_t)param;
  avr_t *avr = sensor.avr;
  int level = value ? 1 : 0;
  if (level == sonar_trig_level[k]) return;
  sonar_trig_level[k] = level;
  if (level) {
    sonar_trig_rise[k] = avr->cycle;
    return;
  }
  /* falling edge: a trigger pulse of at least 10 us starts a measurement */
  if (avr->cycle - sonar_trig_rise[k] < 10 * CYCLES_PER_US || sonar_busy[k] || isnan(sonar_metres[k])) return;
  sonar_busy[k] = 1;
  ++sonar_pings[k];
  avr_cycle_timer_register(avr, SONAR_BURST_US * CYCLES_PER_US, sonar_echo_start, (void *)(intptr_t)k);
}

/* ------------------------------------------------------------------------ */
/* sensor board: switches                                                   */

static const struct {
  const char *name;
  char port;
  int pin;
} switches[3] = {{"bumper", 'F', 5}, {"green", 'F', 4}, {"black", 'F', 3}};

/* ------------------------------------------------------------------------ */
/* motor board: first-order motors and quadrature encoders                  */

#define MOTOR_STEP_US 20u
typedef struct {
  double speed;     /* rev/s */
  double position;  /* counts */
  long long count;  /* counts already shown on the encoder lines */
  char a_port, b_port;
  int a_pin, b_pin;
  int ocr_reg, com_bit, dir_bit;
  double duty;
} motor_side_t;

static motor_side_t sides[2] = {
    {0, 0, 0, 'E', 'E', 4, 5, REG_OCR4AL, BIT_COM4A1, 5, 0},
    {0, 0, 0, 'D', 'D', 3, 2, REG_OCR4BL, BIT_COM4B1, 6, 0},
};
static double motor_gain = 7.5; /* no-load rev/s at full duty */
static double motor_tau = 0.14; /* s */
static avr_cycle_count_t trace_period = 0;
static avr_cycle_count_t next_trace = 0;
static const uint8_t gray[4] = {0, 1, 3, 2};
static const double counts_per_rev = 1632.67;

static double read_duty(avr_t *avr, motor_side_t *side) {
  uint16_t top = (uint16_t)(avr->data[REG_ICR4L] | avr->data[REG_ICR4L + 1] << 8);
  uint16_t ocr = (uint16_t)(avr->data[side->ocr_reg] | avr->data[side->ocr_reg + 1] << 8);
  int connected = (avr->data[REG_TCCR4A] >> side->com_bit) & 1;
  int reverse = (avr->data[REG_PORTH] >> side->dir_bit) & 1;
  if (!connected || top == 0 || ocr == 0) return 0.0;
  double duty = ocr >= top ? 1.0 : (double)ocr / top;
  return reverse ? -duty : duty;
}

static void show_count(avr_t *avr, motor_side_t *side) {
  uint8_t state = gray[(unsigned long long)side->count & 3];
  set_pin(avr, side->a_port, side->a_pin, (state >> 1) & 1);
  set_pin(avr, side->b_port, side->b_pin, state & 1);
}

static avr_cycle_count_t motor_step(avr_t *avr, avr_cycle_count_t when, void *param) {
  (void)param;
  const double dt = MOTOR_STEP_US * 1e-6;
  const double blend = 1.0 - exp(-dt / motor_tau);
  for (int s = 0; s < 2; ++s) {
    motor_side_t *side = &sides[s];
    side->duty = read_duty(avr, side);
    side->speed += (motor_gain * side->duty - side->speed) * blend;
    side->position += side->speed * dt * counts_per_rev;
    long long target = (long long)floor(side->position);
    while (side->count != target) { /* at most one step per 20 us at these speeds */
      side->count += side->count < target ? 1 : -1;
      show_count(avr, side);
    }
  }
  if (trace_period && avr->cycle >= next_trace) {
    printf("motor %llu %.5f %.5f %.4f %.4f\n", (unsigned long long)avr->cycle, sides[0].speed, sides[1].speed,
           sides[0].duty, sides[1].duty);
    next_trace = avr->cycle + trace_period;
  }
  return when + MOTOR_STEP_US * CYCLES_PER_US;
}

/* ------------------------------------------------------------------------ */
/* boards                                                                   */

static void load_board(board_t *b, const char *name, const char *elf) {
  elf_firmware_t firmware;
  memset(&firmware, 0, sizeof firmware);
  if (elf_read_firmware(elf, &firmware) != 0) {
    fprintf(stderr, "board_emulator: cannot read the firmware %s\n", elf);
    exit(2);
  }
  /* Arduino ELFs do not record their MCU: it is a Mega 2560 at 16 MHz. */
  strcpy(firmware.mmcu, "atmega2560");
  firmware.frequency = FREQUENCY;
  b->name = name;
  b->avr = avr_make_mcu_by_name(firmware.mmcu);
  if (!b->avr) {
    fprintf(stderr, "board_emulator: this simavr has no atmega2560\n");
    exit(2);
  }
  avr_init(b->avr);
  b->avr->log = LOG_WARNING;
  avr_load_firmware(b->avr, &firmware);
  /* Neither firmware uses level-triggered external interrupts. Left on,
   * simavr polls every low INT pin on every cycle from reset (when the mode
   * is still "low level") - slow, and it raises spurious interrupts. */
  for (uint8_t k = 0; k < 8; ++k) avr_extint_set_strict_lvl_trig(b->avr, k, 0);
  for (int u = 0; u < 4; ++u) {
    b->refs[u].board = b;
    b->refs[u].uart = u;
    quiet_uart(b->avr, u);
  }
  boards[board_count++] = b;
}

static void setup_sensor(void) {
  avr_t *avr = sensor.avr;
  /* The pty: simavr's uart_pty prints on stdout, which is our event channel. */
  fflush(stdout);
  int saved = dup(STDOUT_FILENO);
  dup2(STDERR_FILENO, STDOUT_FILENO);
  uart_pty_init(avr, &pty);
  uart_pty_connect(&pty, '0');
  fflush(stdout);
  dup2(saved, STDOUT_FILENO);
  close(saved);
  snprintf(pty_path, sizeof pty_path, "%s", pty.port[0].slavename);
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT), uart_input_hook,
                          &sensor.refs[0]);
  /* Hold the slave end open, in raw mode: with no process on it, reads of the
   * master fail and uart_pty feeds garbage to the AVR; and a cooked slave
   * would echo the board's own bytes back into its receiver. */
  int slave = open(pty_path, O_RDWR | O_NOCTTY);
  if (slave >= 0) {
    struct termios tio;
    tcgetattr(slave, &tio);
    cfmakeraw(&tio);
    tcsetattr(slave, TCSANOW, &tio);
  }

  /* RC and echo lines start low, as simavr's pins do: they are only raised
   * once the firmware has configured its interrupts. */
  avr_cycle_timer_register(avr, (avr_cycle_count_t)RC_FRAME_US * CYCLES_PER_US, rc_frame, NULL);
  for (int k = 0; k < SONAR_COUNT; ++k) {
    sonar_metres[k] = -1.0;
    avr_irq_register_notify(pin_irq(avr, sonar_pins[k].trig_port, sonar_pins[k].trig_pin), sonar_trigger_hook,
                            (void *)(intptr_t)k);
  }
  for (int k = 0; k < 3; ++k) set_pin(avr, switches[k].port, switches[k].pin, 1); /* released: pulled up */
}

static void setup_motor(void) {
  /* The encoder lines start low (state 00 = count 0), as simavr's pins do. */
  avr_cycle_timer_register(motor.avr, MOTOR_STEP_US * CYCLES_PER_US, motor_step, NULL);
}

static void wire_boards(void) {
  avr_connect_irq(avr_io_getirq(sensor.avr, AVR_IOCTL_UART_GETIRQ('2'), UART_IRQ_OUTPUT),
                  avr_io_getirq(motor.avr, AVR_IOCTL_UART_GETIRQ('2'), UART_IRQ_INPUT));
  avr_connect_irq(avr_io_getirq(motor.avr, AVR_IOCTL_UART_GETIRQ('2'), UART_IRQ_OUTPUT),
                  avr_io_getirq(sensor.avr, AVR_IOCTL_UART_GETIRQ('2'), UART_IRQ_INPUT));
}

/* ------------------------------------------------------------------------ */
/* commands                                                                 */

static char line_buffer[16384];
static size_t line_length = 0;

static board_t *board_named(const char *name) {
  for (int i = 0; i < board_count; ++i)
    if (strcmp(boards[i]->name, name) == 0) return boards[i];
  return NULL;
}

static int command(char *line) {
  char *argv[8];
  int argc = 0;
  char copy[sizeof line_buffer];
  snprintf(copy, sizeof copy, "%s", line);
  for (char *tok = strtok(copy, " \t\r\n"); tok && argc < 8; tok = strtok(NULL, " \t\r\n")) argv[argc++] = tok;
  if (argc == 0) return 0;
  const char *verb = argv[0];

  if (strcmp(verb, "quit") == 0) {
    fflush(stdout);
    _exit(0); /* not uart_pty_stop(): it can hang in pthread_join */
  }
  if (strcmp(verb, "query") == 0) {
    printf("state %llu", (unsigned long long)now_cycles());
    for (int i = 0; i < board_count; ++i) printf(" %s_cycle=%llu", boards[i]->name, (unsigned long long)boards[i]->avr->cycle);
    if (sensor.avr)
      for (int k = 0; k < SONAR_COUNT; ++k) printf(" pings%d=%lu", k + 1, sonar_pings[k]);
    if (motor.avr) printf(" left=%.5f right=%.5f", sides[0].speed, sides[1].speed);
    printf("\n");
    return 0;
  }
  if (strcmp(verb, "rf") == 0 && argc == 4 && sensor.avr) {
    for (int k = 0; k < 3; ++k) rc_width_us[k] = (unsigned)strtoul(argv[1 + k], NULL, 10);
    return 1;
  }
  if (strcmp(verb, "sonar") == 0 && argc == 3 && sensor.avr) {
    int k = atoi(argv[1]) - 1;
    if (k < 0 || k >= SONAR_COUNT) return -1;
    if (strcmp(argv[2], "none") == 0) {
      sonar_metres[k] = -1.0;
    } else if (strcmp(argv[2], "dead") == 0) {
      sonar_metres[k] = NAN;
    } else {
      char *end;
      double m = strtod(argv[2], &end);
      if (*end || !(m >= 0.0)) return -1;
      sonar_metres[k] = m;
    }
    return 1;
  }
  if (strcmp(verb, "switch") == 0 && argc == 3 && sensor.avr) {
    for (int k = 0; k < 3; ++k) {
      if (strcmp(argv[1], switches[k].name) == 0) {
        set_pin(sensor.avr, switches[k].port, switches[k].pin, atoi(argv[2]) ? 0 : 1); /* pressed pulls low */
        return 1;
      }
    }
    return -1;
  }
  if ((strcmp(verb, "inject") == 0 && argc == 4) || (strcmp(verb, "repeat") == 0 && argc == 5)) {
    board_t *b = board_named(argv[1]);
    int uart = atoi(argv[2]);
    if (!b || uart < 0 || uart > 3 || !b->injectable[uart]) return -1;
    injector_t *q = &b->inject[uart];
    if (verb[0] == 'i') {
      uint8_t bytes[4096];
      size_t n;
      if (parse_hex(argv[3], bytes, sizeof bytes, &n) != 0 || inject(b, uart, bytes, n) != 0) return -1;
      return 1;
    }
    if (strcmp(argv[4], "off") == 0) {
      q->repeat_len = 0;
      return 1;
    }
    double ms = atof(argv[3]);
    if (!(ms >= 1.0) || parse_hex(argv[4], q->repeat, sizeof q->repeat, &q->repeat_len) != 0) return -1;
    int was_running = q->repeat_period != 0 && q->repeat_len;
    q->repeat_period = (avr_cycle_count_t)(ms * FREQUENCY / 1000.0);
    if (!was_running) avr_cycle_timer_register(b->avr, 1, repeat_timer, &b->refs[uart]);
    return 1;
  }
  if (strcmp(verb, "motor") == 0 && argc == 3 && motor.avr) {
    double k = atof(argv[1]), tau = atof(argv[2]);
    if (!(k > 0) || !(tau > 0)) return -1;
    motor_gain = k;
    motor_tau = tau;
    return 1;
  }
  if (strcmp(verb, "trace") == 0 && argc == 2 && motor.avr) {
    double ms = atof(argv[1]);
    trace_period = ms > 0 ? (avr_cycle_count_t)(ms * FREQUENCY / 1000.0) : 0;
    next_trace = motor.avr->cycle;
    return 1;
  }
  return -1;
}

static void poll_stdin(void) {
  struct pollfd p = {STDIN_FILENO, POLLIN, 0};
  while (poll(&p, 1, 0) > 0) {
    char chunk[4096];
    ssize_t n = read(STDIN_FILENO, chunk, sizeof chunk);
    if (n <= 0) {
      fflush(stdout);
      _exit(0); /* the controlling process went away */
    }
    for (ssize_t i = 0; i < n; ++i) {
      if (chunk[i] != '\n') {
        if (line_length < sizeof line_buffer - 1) line_buffer[line_length++] = chunk[i];
        continue;
      }
      line_buffer[line_length] = 0;
      line_length = 0;
      int result = command(line_buffer);
      if (result > 0) printf("ok %llu %s\n", (unsigned long long)now_cycles(), line_buffer);
      if (result < 0) printf("error cannot do: %s\n", line_buffer);
    }
  }
  fflush(stdout);
}

static double wall_seconds(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

int main(int argc, char **argv) {
  const char *sensor_elf = NULL, *motor_elf = NULL;
  int realtime = 0;
  for (int i = 1; i < argc; ++i) {
    if (strcmp(argv[i], "--sensor") == 0 && i + 1 < argc) {
      sensor_elf = argv[++i];
    } else if (strcmp(argv[i], "--motor") == 0 && i + 1 < argc) {
      motor_elf = argv[++i];
    } else if (strcmp(argv[i], "--realtime") == 0) {
      realtime = 1;
    } else {
      fprintf(stderr, "usage: %s [--sensor ELF] [--motor ELF] [--realtime]\n", argv[0]);
      return 2;
    }
  }
  if (!sensor_elf && !motor_elf) {
    fprintf(stderr, "board_emulator: give --sensor ELF, --motor ELF or both\n");
    return 2;
  }
  setvbuf(stdout, NULL, _IOLBF, 0);
  avr_global_logger_set(simavr_logger);
  if (sensor_elf) load_board(&sensor, "sensor", sensor_elf);
  if (motor_elf) load_board(&motor, "motor", motor_elf);
  if (sensor.avr) setup_sensor();
  if (motor.avr) setup_motor();
  if (sensor.avr && motor.avr) {
    wire_boards();
    capture_uart(&sensor, 2); /* tapped, for the tests */
    capture_uart(&motor, 2);
  } else {
    capture_uart(boards[0], 2);
    boards[0]->injectable[2] = 1; /* the test plays the other board */
  }
  printf("ready %s%s%s pty=%s frequency=%u\n", sensor.avr ? "sensor" : "", sensor.avr && motor.avr ? "+" : "",
         motor.avr ? "motor" : "", pty_path, FREQUENCY);
  fflush(stdout);

  const double wall_start = wall_seconds();
  avr_cycle_count_t target = 0, next_poll = 0;
  for (;;) {
    target += SLICE_CYCLES;
    for (int i = 0; i < board_count; ++i) {
      avr_t *avr = boards[i]->avr;
      while (avr->cycle < target) {
        int state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed) {
          printf("crashed %s %llu state=%d\n", boards[i]->name, (unsigned long long)avr->cycle, state);
          fflush(stdout);
          _exit(3);
        }
      }
    }
    if (target >= next_poll) {
      next_poll = target + POLL_CYCLES;
      poll_stdin();
      if (realtime) {
        double ahead = (double)target / FREQUENCY - (wall_seconds() - wall_start);
        if (ahead > 0) {
          struct timespec pause = {(time_t)ahead, (long)((ahead - (double)(time_t)ahead) * 1e9)};
          nanosleep(&pause, NULL);
        }
      }
    }
  }
}
