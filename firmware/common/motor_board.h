// The motor board's behaviour, free of Arduino calls: setpoints in, one
// speed-controller step per timer sample, measured speeds out. The sketch
// (motor_board/motor_board.ino) counts the encoders in interrupts, calls
// sample() when the sample timer fires and writes the duties to the driver.
#ifndef ROBOMAGELLAN_MOTOR_BOARD_H
#define ROBOMAGELLAN_MOTOR_BOARD_H

#include <stdint.h>

#include "config.h"
#include "link.h"
#include "protocol.h"
#include "rf_logic.h"
#include "speed_control.h"

namespace rm {

struct MotorDuties {
  int16_t left = 0;   // per mille, negative = reverse
  int16_t right = 0;
};

class MotorBoard {
 public:
  explicit MotorBoard(Sink& sensor, const PidGains& gains = kDefaultGains)
      : link(sensor, kSensorToMotor), left_pid_(gains), right_pid_(gains) {}

  void begin(uint32_t now_ms) {
    link.flush_line();
    send_counters();
    last_counters_ms_ = now_ms;
  }

  void on_byte(uint8_t byte, uint32_t now_ms) {
    if (!link.push(byte)) return;
    const FrameDecoder& frame = link.decoder();
    for (uint8_t i = 0; i < frame.count(); ++i) {
      const Datum d = frame.datum(i);
      int32_t value = 0;
      const DatumCheck check = link.check(d, &value);
      if (check != DatumCheck::kAccepted && check != DatumCheck::kClamped) continue;
      if (d.id == SETPOINT_LEFT) {
        left_.value = value;
        left_.seen = true;
        left_.stamp_ms = now_ms;
      } else if (d.id == SETPOINT_RIGHT) {
        right_.value = value;
        right_.seen = true;
        right_.stamp_ms = now_ms;
      }
    }
  }

  // One controller step, every kSpeedSamplePeriodMs from the sample timer:
  // the encoder counts since the previous sample in, the duties out.
  MotorDuties sample(int32_t left_counts, int32_t right_counts, uint32_t now_ms) {
    const float dt = kSpeedSamplePeriodMs * 0.001f;
    const float left_speed = float(left_counts) / (kEncoderCountsPerRev * dt);
    const float right_speed = float(right_counts) / (kEncoderCountsPerRev * dt);
    reason_ = setpoint_state(now_ms);
    MotorDuties duties;
    if (reason_ == kDriving) {
      duties.left = to_permille(left_pid_.update(left_.value * 0.001f, left_speed, dt));
      duties.right = to_permille(right_pid_.update(right_.value * 0.001f, right_speed, dt));
    } else {
      left_pid_.reset();
      right_pid_.reset();
    }
    link.add(MEASURED_LEFT, to_milli(left_speed));
    link.add(MEASURED_RIGHT, to_milli(right_speed));
    link.add(DUTY_LEFT, duties.left);
    link.add(DUTY_RIGHT, duties.right);
    link.send();
    duties_ = duties;
    return duties;
  }

  // Every loop pass: status and counters. Returns true when the setpoints
  // have just gone stale: the motors must be switched off now, not at the
  // next sample.
  bool tick(uint32_t now_ms) {
    bool switch_off = false;
    if (reason_ == kDriving && setpoint_state(now_ms) != kDriving) {
      reason_ = kSetpointTimeout;
      left_pid_.reset();
      right_pid_.reset();
      duties_ = MotorDuties();
      switch_off = true;
    }
    if (reason_ != reported_reason_ || !fresh(now_ms, last_status_ms_, kStatusPeriodMs - 1)) {
      link.add(HEARTBEAT_MOTOR, int32_t(now_ms & 0x7FFFFFFF));
      link.add(MOTOR_STOP_REASON, reason_);
      link.send();
      reported_reason_ = reason_;
      last_status_ms_ = now_ms;
    }
    if (!fresh(now_ms, last_counters_ms_, kCountersPeriodMs - 1)) {
      send_counters();
      last_counters_ms_ = now_ms;
    }
    return switch_off;
  }

  StopReason reason() const { return reason_; }
  MotorDuties duties() const { return duties_; }

  Link link;

 private:
  struct Setpoint {
    int32_t value = 0;
    bool seen = false;
    uint32_t stamp_ms = 0;
  };

  StopReason setpoint_state(uint32_t now_ms) const {
    if (!left_.seen || !right_.seen) return kNoCommandYet;
    if (!fresh(now_ms, left_.stamp_ms, kMotorSetpointTimeoutMs) || !fresh(now_ms, right_.stamp_ms, kMotorSetpointTimeoutMs))
      return kSetpointTimeout;
    return kDriving;
  }

  static int16_t to_permille(float duty) { return int16_t(duty * 1000.0f + (duty >= 0 ? 0.5f : -0.5f)); }
  static int32_t to_milli(float speed) { return int32_t(speed * 1000.0f + (speed >= 0 ? 0.5f : -0.5f)); }

  void send_counters() {
    const DecoderCounters& c = link.decoder().counters;
    link.add(FIRMWARE_VERSION, firmware_version(kMotorBoard, kFirmwareMajor, kFirmwareMinor));
    link.add(MOTOR_RX_FRAMES, c.frames);
    link.add(MOTOR_RX_CRC_ERRORS, c.crc_errors);
    link.add(MOTOR_RX_FRAMING_ERRORS, c.framing_errors + c.oversize);
    link.add(MOTOR_RX_UNKNOWN_IDS, link.counters.unexpected_ids);
    link.add(MOTOR_RX_OUT_OF_RANGE, link.counters.out_of_range);
    link.add(MOTOR_RX_SEQ_GAPS, c.seq_gaps);
    link.add(MOTOR_TX_DROPPED, link.counters.tx_dropped);
    link.send();
  }

  SpeedPid left_pid_;
  SpeedPid right_pid_;
  Setpoint left_;
  Setpoint right_;
  StopReason reason_ = kNoCommandYet;
  StopReason reported_reason_ = kNoCommandYet;
  MotorDuties duties_;
  uint32_t last_status_ms_ = 0;
  uint32_t last_counters_ms_ = 0;
};

}  // namespace rm

#endif  // ROBOMAGELLAN_MOTOR_BOARD_H
