// The RF remote and the one rule that decides what the motors get.
//
// SPEC section 7: in *manual* mode the RC remote drives the robot like an RC
// car and serial commands are ignored; in *autonomous* mode the Pi's wheel
// setpoints reach the motor board only while the remote's trigger is held
// (the competition's dead-man switch). On top of the original firmware this
// stops the motors when the RC signal is lost, when the Pi's heartbeat goes
// missing and when its setpoints go stale.
#ifndef ROBOMAGELLAN_RF_LOGIC_H
#define ROBOMAGELLAN_RF_LOGIC_H

#include <stdint.h>

#include "config.h"
#include "protocol.h"

namespace rm {

// True while `stamp` is at most `timeout` before `now` (wrap-safe).
inline bool fresh(uint32_t now, uint32_t stamp, uint32_t timeout) { return uint32_t(now - stamp) <= timeout; }

// The latest valid pulse of one RC channel.
struct RcChannel {
  uint16_t width_us = 0;
  uint32_t stamp_ms = 0;
  bool seen = false;
};

// Accept a measured pulse width; glitches outside the valid range are
// refused (and the channel keeps ageing towards "signal lost").
inline bool accept_rc_pulse(RcChannel& channel, uint16_t width_us, uint32_t now_ms) {
  if (width_us < kRcMinValidUs || width_us > kRcMaxValidUs) return false;
  channel.width_us = width_us;
  channel.stamp_ms = now_ms;
  channel.seen = true;
  return true;
}

struct RfState {
  bool signal = false;   // all three channels fresh
  bool manual = false;   // mode switch in manual
  bool trigger = false;  // dead-man trigger held
};

inline RfState rf_state(const RcChannel channels[3], uint32_t now_ms) {
  RfState rf;
  rf.signal = true;
  for (uint8_t k = 0; k < 3; ++k) {
    if (!channels[k].seen || !fresh(now_ms, channels[k].stamp_ms, kRcTimeoutMs)) rf.signal = false;
  }
  if (!rf.signal) return rf;
  rf.manual = channels[0].width_us > kRcManualAboveUs;
  rf.trigger = channels[1].width_us >= kRcTriggerHeldUs;
  return rf;
}

inline uint8_t rf_mode_value(const RfState& rf) {
  if (!rf.signal) return kRfNoSignal;
  return rf.manual ? kRfManual : kRfAutonomous;
}

// One stick axis in per mille of full deflection, with a deadband around
// neutral (so a centred stick is exactly 0).
inline int32_t rc_axis_permille(uint16_t width_us) {
  int32_t d = int32_t(width_us) - int32_t(kRcNeutralUs);
  const int32_t band = kRcDeadbandUs;
  const int32_t span = int32_t(kRcSpanUs) - band;
  if (d > -band && d < band) return 0;
  d += d > 0 ? -band : band;
  if (d > span) d = span;
  if (d < -span) d = -span;
  return d * 1000 / span;
}

struct WheelSetpoints {
  int32_t left = 0;   // mrev/s
  int32_t right = 0;  // mrev/s
};

// Manual (transport) driving: channel 2 is the throttle, channel 3 the
// steering (above neutral turns right), mixed like an RC tank and scaled so
// that neither side exceeds kManualMaxMrev. The original added a fixed
// +-2 rev/s jump past a 0.5 rev/s threshold; this is proportional.
inline WheelSetpoints manual_setpoints(uint16_t throttle_us, uint16_t steering_us) {
  const int32_t throttle = rc_axis_permille(throttle_us);
  const int32_t steering = rc_axis_permille(steering_us);
  int32_t left = throttle + steering;
  int32_t right = throttle - steering;
  const int32_t peak = left > right ? (left > -right ? left : -right) : (right > -left ? right : -left);
  if (peak > 1000) {
    left = left * 1000 / peak;
    right = right * 1000 / peak;
  }
  return WheelSetpoints{left * kManualMaxMrev / 1000, right * kManualMaxMrev / 1000};
}

// What the sensor board knows about the Pi's commands.
struct PiCommand {
  bool heartbeat_seen = false;
  uint32_t heartbeat_ms = 0;
  bool left_seen = false;
  uint32_t left_ms = 0;
  int32_t left = 0;
  bool right_seen = false;
  uint32_t right_ms = 0;
  int32_t right = 0;
};

struct GateDecision {
  WheelSetpoints wheels;
  StopReason reason = kNoCommandYet;
};

// The sensor board's decision, every loop pass: what the motor board gets
// and why. Order matters: the remote (a person) overrides the Pi.
inline GateDecision drive_gate(const RfState& rf, const RcChannel channels[3], const PiCommand& pi, uint32_t now_ms) {
  GateDecision out;
  if (!rf.signal) {
    out.reason = kRfSignalLost;
  } else if (rf.manual) {
    out.reason = kManualMode;
    out.wheels = manual_setpoints(channels[1].width_us, channels[2].width_us);
  } else if (!rf.trigger) {
    out.reason = kTriggerReleased;
  } else if (!pi.heartbeat_seen) {
    out.reason = kNoCommandYet;
  } else if (!fresh(now_ms, pi.heartbeat_ms, kHeartbeatTimeoutMs)) {
    out.reason = kHeartbeatLost;
  } else if (!pi.left_seen || !pi.right_seen) {
    out.reason = kNoCommandYet;
  } else if (!fresh(now_ms, pi.left_ms, kSetpointTimeoutMs) || !fresh(now_ms, pi.right_ms, kSetpointTimeoutMs)) {
    out.reason = kSetpointTimeout;
  } else {
    out.reason = kDriving;
    out.wheels = WheelSetpoints{pi.left, pi.right};
  }
  return out;
}

}  // namespace rm

#endif  // ROBOMAGELLAN_RF_LOGIC_H
