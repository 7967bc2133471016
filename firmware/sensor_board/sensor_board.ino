// Sensor board (Arduino Mega 2560 #1): sonars, bumper, panel buttons and the
// RC receiver in; the Pi's link on the USB serial port; the motor board's
// link on UART2. The behaviour lives in common/sensor_board.h (tested on the
// host); this file is the wiring: interrupts that time-stamp edges, and a
// loop that never blocks. Pins: docs/hardware.md, "Wiring".
#include "sensor_board.h"
#include "serial_sink.h"

namespace {

// --- Pins --------------------------------------------------------------------
// Sonar triggers US1..US11: D22..D29 (PA0..PA7) and D30..D32 (PC7..PC5).
// Sonar echoes: US1..US8 on port B (PCINT0..7: D53 D52 D51 D50 D10 D11 D12
// D13), US9 on INT0 (D21), US10 on INT1 (D20), US11 on INT2 (D19).
// RC receiver: ch1 (mode) on INT4 (D2), ch2 (trigger) on INT5 (D3), ch3
// (steering) on INT3 (D18). UART1 and I2C are not used: their pins are
// interrupts here.
const uint8_t kBumperPin = A5;  // switches to ground, internal pull-ups
const uint8_t kGreenPin = A4;
const uint8_t kBlackPin = A3;

rm::SerialSink pi_sink(Serial);
rm::SerialSink motor_sink(Serial2);
rm::SensorBoard board(pi_sink, motor_sink);

rm::EchoCapture echoes;
rm::SonarSequencer sequencer;
uint16_t reported = 0;  // sonars of the current slot already sent

volatile uint8_t last_pinb = 0;

// RC pulse widths, measured between the edges of each channel.
volatile uint32_t rc_rise_us[3];
volatile uint16_t rc_width_us[3];
volatile uint8_t rc_new = 0;

uint32_t last_input_sample_ms = 0;

inline void rc_edge(uint8_t channel, bool high) {
  const uint32_t now = micros();
  if (high) {
    rc_rise_us[channel] = now;
  } else {
    const uint32_t width = now - rc_rise_us[channel];
    rc_width_us[channel] = width > 0xFFFF ? 0xFFFF : uint16_t(width);
    rc_new = rc_new | uint8_t(1u << channel);
  }
}

void service_rc(uint32_t now_ms) {
  uint16_t widths[3];
  noInterrupts();
  const uint8_t fresh = rc_new;
  rc_new = 0;
  for (uint8_t k = 0; k < 3; ++k) widths[k] = rc_width_us[k];
  interrupts();
  for (uint8_t k = 0; k < 3; ++k) {
    if (fresh & (1u << k)) board.on_rc_pulse(k, widths[k], now_ms);
  }
}

// Trigger pulse for the sonars in `mask`: US1..US8 are PA0..PA7, US9..US11
// are PC7..PC5. The 12 us of busy waiting are the only wait in the loop.
void trigger(uint16_t mask) {
  const uint8_t on_a = uint8_t(mask & 0xFF);
  uint8_t on_c = 0;
  for (uint8_t k = 8; k < rm::kSonarCount; ++k) {
    if (mask & (1u << k)) on_c |= uint8_t(1u << (15 - k));
  }
  noInterrupts();
  PORTA |= on_a;
  PORTC |= on_c;
  interrupts();
  delayMicroseconds(12);  // HC-SR04: at least 10 us
  noInterrupts();
  PORTA &= uint8_t(~on_a);
  PORTC &= uint8_t(~on_c);
  interrupts();
}

void service_sonars() {
  noInterrupts();
  const uint16_t done = echoes.done;
  interrupts();
  const uint16_t finished = done & uint16_t(~reported);
  for (uint8_t k = 0; k < rm::kSonarCount; ++k) {
    if (!(finished & (1u << k))) continue;
    noInterrupts();
    const uint32_t width = echoes.width_us[k];
    interrupts();
    board.on_sonar(k, rm::echo_to_mm(width));
  }
  reported |= finished;

  const uint32_t now_us = micros();
  if (sequencer.slot_over(now_us)) {
    const uint16_t silent = sequencer.current_mask() & uint16_t(~reported);
    for (uint8_t k = 0; k < rm::kSonarCount; ++k) {
      if (silent & (1u << k)) board.on_sonar(k, rm::kNoEcho);
    }
    const uint16_t mask = sequencer.next_slot(now_us);
    noInterrupts();
    echoes.arm(mask);
    interrupts();
    reported = 0;
  }
  const uint16_t due = sequencer.due_triggers(now_us);
  if (due) trigger(due);
}

}  // namespace

ISR(PCINT0_vect) {
  const uint32_t now = micros();
  const uint8_t pins = PINB;
  const uint8_t changed = pins ^ last_pinb;
  last_pinb = pins;
  for (uint8_t bit = 0; bit < 8; ++bit) {
    if (changed & (1u << bit)) echoes.edge(bit, pins & (1u << bit), now);
  }
}

ISR(INT0_vect) { echoes.edge(8, PIND & _BV(PD0), micros()); }
ISR(INT1_vect) { echoes.edge(9, PIND & _BV(PD1), micros()); }
ISR(INT2_vect) { echoes.edge(10, PIND & _BV(PD2), micros()); }
ISR(INT4_vect) { rc_edge(0, PINE & _BV(PE4)); }
ISR(INT5_vect) { rc_edge(1, PINE & _BV(PE5)); }
ISR(INT3_vect) { rc_edge(2, PIND & _BV(PD3)); }

void setup() {
  Serial.begin(rm::kBaudRate);
  Serial2.begin(rm::kBaudRate);
  PORTA = 0;
  DDRA = 0xFF;
  PORTC &= uint8_t(~(_BV(PC7) | _BV(PC6) | _BV(PC5)));
  DDRC |= _BV(PC7) | _BV(PC6) | _BV(PC5);
  pinMode(kBumperPin, INPUT_PULLUP);
  pinMode(kGreenPin, INPUT_PULLUP);
  pinMode(kBlackPin, INPUT_PULLUP);
  // Echo and RC inputs (high-impedance inputs, the sensors drive them).
  DDRB = 0;
  DDRD &= uint8_t(~(_BV(PD0) | _BV(PD1) | _BV(PD2) | _BV(PD3)));
  DDRE &= uint8_t(~(_BV(PE4) | _BV(PE5)));
  last_pinb = PINB;
  PCMSK0 = 0xFF;  // PB0..PB7
  PCICR |= _BV(PCIE0);
  EICRA = _BV(ISC00) | _BV(ISC10) | _BV(ISC20) | _BV(ISC30);  // INT0..INT3 on any edge
  EICRB = (EICRB & 0xF0) | _BV(ISC40) | _BV(ISC50);          // INT4, INT5 on any edge
  EIMSK |= _BV(INT0) | _BV(INT1) | _BV(INT2) | _BV(INT3) | _BV(INT4) | _BV(INT5);
  board.begin(millis());
}

void loop() {
  const uint32_t now_ms = millis();
  while (Serial.available() > 0) board.on_pi_byte(uint8_t(Serial.read()), now_ms);
  while (Serial2.available() > 0) board.on_motor_byte(uint8_t(Serial2.read()), now_ms);
  service_rc(now_ms);
  if (uint32_t(now_ms - last_input_sample_ms) >= rm::kInputSamplePeriodMs) {
    last_input_sample_ms = now_ms;
    board.on_inputs(digitalRead(kBumperPin) == LOW, digitalRead(kGreenPin) == LOW, digitalRead(kBlackPin) == LOW);
  }
  service_sonars();
  board.tick(now_ms);
}
