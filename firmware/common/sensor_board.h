// The sensor board's behaviour, free of Arduino calls so the host tests can
// drive it: the sketch (sensor_board/sensor_board.ino) only moves bytes
// between the UARTs and this object, time-stamps RC pulses and sonar echoes
// in its interrupts, and samples the buttons.
//
// Every loop pass the board decides what the motor board gets (drive_gate):
// the Pi's setpoints in autonomous mode with the trigger held and a fresh
// heartbeat, the RC sticks in manual mode, zero otherwise - sent at once
// when the decision becomes a stop, and every kForwardPeriodMs anyway.
#ifndef ROBOMAGELLAN_SENSOR_BOARD_H
#define ROBOMAGELLAN_SENSOR_BOARD_H

#include <stdint.h>

#include "config.h"
#include "link.h"
#include "protocol.h"
#include "rf_logic.h"
#include "sonar.h"

namespace rm {

// A switch input that changes state after kDebounceSamples equal samples.
class Debouncer {
 public:
  // Returns true when the debounced state changed.
  bool sample(bool raw) {
    if (raw == state_) {
      run_ = 0;
      return false;
    }
    if (++run_ < kDebounceSamples) return false;
    run_ = 0;
    state_ = raw;
    return true;
  }
  bool state() const { return state_; }

 private:
  bool state_ = false;
  uint8_t run_ = 0;
};

class SensorBoard {
 public:
  SensorBoard(Sink& pi, Sink& motor) : pi_link(pi, kPiToSensor), motor_link(motor, kMotorToSensor) {}

  // At boot: end any partial frame on both lines and say who we are.
  void begin(uint32_t now_ms) {
    pi_link.flush_line();
    motor_link.flush_line();
    send_counters();
    last_counters_ms_ = now_ms;
  }

  void on_pi_byte(uint8_t byte, uint32_t now_ms) {
    if (!pi_link.push(byte)) return;
    const FrameDecoder& frame = pi_link.decoder();
    for (uint8_t i = 0; i < frame.count(); ++i) {
      const Datum d = frame.datum(i);
      int32_t value = 0;
      const DatumCheck check = pi_link.check(d, &value);
      if (check != DatumCheck::kAccepted && check != DatumCheck::kClamped) continue;
      switch (d.id) {
        case HEARTBEAT_PI:
          pi_.heartbeat_seen = true;
          pi_.heartbeat_ms = now_ms;
          break;
        case SETPOINT_LEFT:
          pi_.left = value;
          pi_.left_seen = true;
          pi_.left_ms = now_ms;
          forward_due_ = true;
          break;
        case SETPOINT_RIGHT:
          pi_.right = value;
          pi_.right_seen = true;
          pi_.right_ms = now_ms;
          forward_due_ = true;
          break;
        case ECHO_REQUEST:
          pi_link.add(ECHO_REPLY, value);
          pi_link.send();
          break;
        default:
          break;
      }
    }
  }

  // Frames from the motor board are relayed to the Pi datum by datum.
  void on_motor_byte(uint8_t byte, uint32_t now_ms) {
    if (!motor_link.push(byte)) return;
    const FrameDecoder& frame = motor_link.decoder();
    for (uint8_t i = 0; i < frame.count(); ++i) {
      const Datum d = frame.datum(i);
      int32_t value = 0;
      if (motor_link.check(d, &value) != DatumCheck::kAccepted) continue;
      if (d.id == HEARTBEAT_MOTOR) {
        motor_seen_ = true;
        motor_ms_ = now_ms;
      }
      pi_link.add(d.id, value);
    }
    pi_link.send();
  }

  // A measured RC pulse (channel 0..2) from the receiver interrupts.
  void on_rc_pulse(uint8_t channel, uint16_t width_us, uint32_t now_ms) {
    if (channel < 3) accept_rc_pulse(rc_[channel], width_us, now_ms);
  }

  // Raw switch states (true = pressed), every kInputSamplePeriodMs.
  void on_inputs(bool bumper, bool green, bool black) {
    bool changed = bumper_.sample(bumper);
    changed = green_.sample(green) || changed;
    changed = black_.sample(black) || changed;
    if (changed) status_due_ = true;
  }

  // A finished sonar measurement (index 0..10, mm or kNoEcho).
  void on_sonar(uint8_t index, int32_t mm) {
    if (index < kSonarCount) pi_link.add(uint8_t(SONAR_1 + index), mm);
  }

  // Every loop pass.
  void tick(uint32_t now_ms) {
    const RfState rf = rf_state(rc_, now_ms);
    const GateDecision decision = drive_gate(rf, rc_, pi_, now_ms);
    const bool stopping = decision.reason != kDriving && decision.reason != kManualMode;
    const bool was_stopping = decision_.reason != kDriving && decision_.reason != kManualMode;
    if (decision.reason != decision_.reason) status_due_ = true;
    if (stopping && !was_stopping) forward_due_ = true;
    const uint8_t mode = rf_mode_value(rf);
    if (mode != rf_mode_ || rf.trigger != rf_.trigger) status_due_ = true;
    decision_ = decision;
    rf_ = rf;
    rf_mode_ = mode;

    if (forward_due_ || !fresh(now_ms, last_forward_ms_, kForwardPeriodMs - 1)) {
      motor_link.add(SETPOINT_LEFT, decision.wheels.left);
      motor_link.add(SETPOINT_RIGHT, decision.wheels.right);
      motor_link.send();
      last_forward_ms_ = now_ms;
      forward_due_ = false;
    }
    if (status_due_ || !fresh(now_ms, last_status_ms_, kStatusPeriodMs - 1)) {
      send_status(now_ms);
      last_status_ms_ = now_ms;
      status_due_ = false;
    }
    if (!fresh(now_ms, last_counters_ms_, kCountersPeriodMs - 1)) {
      send_counters();
      last_counters_ms_ = now_ms;
    }
    pi_link.send();  // queued sonar readings
  }

  const GateDecision& decision() const { return decision_; }
  bool motor_link_ok(uint32_t now_ms) const { return motor_seen_ && fresh(now_ms, motor_ms_, kMotorLinkTimeoutMs); }

  Link pi_link;
  Link motor_link;

 private:
  void send_status(uint32_t now_ms) {
    pi_link.send();
    pi_link.add(HEARTBEAT_SENSOR, int32_t(now_ms & 0x7FFFFFFF));
    pi_link.add(SENSOR_STOP_REASON, decision_.reason);
    pi_link.add(RF_MODE, rf_mode_);
    pi_link.add(RF_TRIGGER, rf_.trigger ? 1 : 0);
    for (uint8_t k = 0; k < 3; ++k) {
      const bool live = rc_[k].seen && fresh(now_ms, rc_[k].stamp_ms, kRcTimeoutMs);
      pi_link.add(uint8_t(RF_CH1 + k), live ? rc_[k].width_us : 0);
    }
    pi_link.add(BUMPER, bumper_.state() ? 1 : 0);
    pi_link.add(BUTTONS, (green_.state() ? kButtonGreen : 0) | (black_.state() ? kButtonBlack : 0));
    pi_link.add(MOTOR_LINK, motor_link_ok(now_ms) ? 1 : 0);
    pi_link.send();
  }

  static void add_counters(Link& out, uint8_t first_id, const Link& of) {
    const DecoderCounters& c = of.decoder().counters;
    out.add(first_id + 0, c.frames);
    out.add(first_id + 1, c.crc_errors);
    out.add(first_id + 2, c.framing_errors + c.oversize);
    out.add(first_id + 3, of.counters.unexpected_ids);
    out.add(first_id + 4, of.counters.out_of_range);
    out.add(first_id + 5, c.seq_gaps);
    out.add(first_id + 6, of.counters.tx_dropped);
  }

  void send_counters() {
    pi_link.send();
    pi_link.add(FIRMWARE_VERSION, firmware_version(kSensorBoard, kFirmwareMajor, kFirmwareMinor));
    add_counters(pi_link, PI_RX_FRAMES, pi_link);
    add_counters(pi_link, MOTOR_LINK_RX_FRAMES, motor_link);
    pi_link.send();
  }

  RcChannel rc_[3];
  PiCommand pi_;
  RfState rf_;
  uint8_t rf_mode_ = kRfNoSignal;
  GateDecision decision_;
  Debouncer bumper_, green_, black_;
  bool motor_seen_ = false;
  uint32_t motor_ms_ = 0;
  bool forward_due_ = true;
  bool status_due_ = true;
  uint32_t last_forward_ms_ = 0;
  uint32_t last_status_ms_ = 0;
  uint32_t last_counters_ms_ = 0;
};

}  // namespace rm

#endif  // ROBOMAGELLAN_SENSOR_BOARD_H
