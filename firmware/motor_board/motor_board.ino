// Motor board (Arduino Mega 2560 #2): wheel encoders in, PWM + direction to
// the motor driver out, setpoints from and measured speeds to the sensor
// board on UART2. The behaviour lives in common/motor_board.h (tested on the
// host); this file is the wiring. Pins: docs/hardware.md, "Wiring".
#include "motor_board.h"
#include "serial_sink.h"

namespace {

// Encoders (x4 decoding, interrupts on every edge of both channels):
// left A = D2 (INT4, PE4), left B = D3 (INT5, PE5),
// right A = D18 (INT3, PD3), right B = D19 (INT2, PD2).
// Driver: left PWM = D6 (OC4A), right PWM = D7 (OC4B), 20 kHz;
// direction left = D8, right = D9 (HIGH = reverse).
const uint8_t kLeftDirPin = 8;
const uint8_t kRightDirPin = 9;
const uint16_t kPwmTop = 799;  // 16 MHz / (799 + 1) = 20 kHz, above hearing

rm::SerialSink sensor_sink(Serial2);
rm::MotorBoard board(sensor_sink);

rm::QuadratureCounter left_encoder;
rm::QuadratureCounter right_encoder;

// Filled by the sample timer: the encoder counts at the sampling instant.
volatile bool sample_due = false;
volatile int32_t sampled_left = 0;
volatile int32_t sampled_right = 0;
int32_t previous_left = 0;
int32_t previous_right = 0;

inline uint8_t left_state() { return uint8_t(((PINE >> PE4) & 1) << 1 | ((PINE >> PE5) & 1)); }
inline uint8_t right_state() { return uint8_t(((PIND >> PD3) & 1) << 1 | ((PIND >> PD2) & 1)); }

void write_duty(volatile uint16_t& ocr, uint8_t dir_pin, int16_t permille) {
  const uint16_t magnitude = uint16_t(permille < 0 ? -permille : permille);
  digitalWrite(dir_pin, permille < 0 ? HIGH : LOW);
  ocr = uint16_t(uint32_t(magnitude > 1000 ? 1000 : magnitude) * kPwmTop / 1000);
}

}  // namespace

ISR(INT4_vect) { left_encoder.update(left_state()); }
ISR(INT5_vect) { left_encoder.update(left_state()); }
ISR(INT3_vect) { right_encoder.update(right_state()); }
ISR(INT2_vect) { right_encoder.update(right_state()); }

// The sample clock: every kSpeedSamplePeriodMs, whatever the loop is doing.
ISR(TIMER1_COMPA_vect) {
  sampled_left = left_encoder.count;
  sampled_right = right_encoder.count;
  sample_due = true;
}

void setup() {
  Serial2.begin(rm::kBaudRate);
  pinMode(2, INPUT_PULLUP);
  pinMode(3, INPUT_PULLUP);
  pinMode(18, INPUT_PULLUP);
  pinMode(19, INPUT_PULLUP);
  left_encoder.state = left_state();
  right_encoder.state = right_state();
  EICRA = (EICRA & 0x0F) | _BV(ISC20) | _BV(ISC30);  // INT2, INT3 on any edge
  EICRB = (EICRB & 0xF0) | _BV(ISC40) | _BV(ISC50);  // INT4, INT5 on any edge
  EIMSK |= _BV(INT2) | _BV(INT3) | _BV(INT4) | _BV(INT5);

  pinMode(kLeftDirPin, OUTPUT);
  pinMode(kRightDirPin, OUTPUT);
  pinMode(6, OUTPUT);
  pinMode(7, OUTPUT);
  // Timer 4: fast PWM, TOP = ICR4, non-inverting on OC4A and OC4B, no prescaler.
  TCCR4A = _BV(COM4A1) | _BV(COM4B1) | _BV(WGM41);
  TCCR4B = _BV(WGM43) | _BV(WGM42) | _BV(CS40);
  ICR4 = kPwmTop;
  OCR4A = 0;
  OCR4B = 0;
  // Timer 1: CTC at 16 MHz / 64 / 5000 = 50 Hz, the controller's sample clock.
  TCCR1A = 0;
  TCCR1B = _BV(WGM12) | _BV(CS11) | _BV(CS10);
  OCR1A = uint16_t(16000000UL / 64 / 1000 * rm::kSpeedSamplePeriodMs - 1);
  TIMSK1 = _BV(OCIE1A);
  board.begin(millis());
}

void loop() {
  const uint32_t now_ms = millis();
  while (Serial2.available() > 0) board.on_byte(uint8_t(Serial2.read()), now_ms);
  if (sample_due) {
    noInterrupts();
    const int32_t left = sampled_left;
    const int32_t right = sampled_right;
    sample_due = false;
    interrupts();
    const rm::MotorDuties duties = board.sample(left - previous_left, right - previous_right, now_ms);
    previous_left = left;
    previous_right = right;
    write_duty(OCR4A, kLeftDirPin, duties.left);
    write_duty(OCR4B, kRightDirPin, duties.right);
  }
  if (board.tick(now_ms)) {
    write_duty(OCR4A, kLeftDirPin, 0);
    write_duty(OCR4B, kRightDirPin, 0);
  }
}
