// Wheel speed control on the motor board: quadrature decoding and a PI(D)
// controller with anti-windup, run at a fixed sample period.
//
// The original board ran an MRAC (model-reference adaptive) controller whose
// adaptation ran on every loop() pass instead of once per sample, so its gain
// depended on how busy the loop was. This is a plain PI sampled by a
// hardware timer; the gains come from a first-order motor model (no-load
// speed K rev/s at full duty, time constant tau): kp = tau / (K * tau_c) and
// ki = kp / tau cancel the motor's pole and leave a first-order closed loop
// of time constant tau_c = 60 ms. Retune kp/ki on the robot if its motors
// differ (docs/hardware.md, "Tuning").
#ifndef ROBOMAGELLAN_SPEED_CONTROL_H
#define ROBOMAGELLAN_SPEED_CONTROL_H

#include <stdint.h>

namespace rm {

// x4 quadrature decoding: index = previous state * 4 + new state, where a
// state is (A << 1) | B. Forward is 00 -> 01 -> 11 -> 10 -> 00. A change of
// both bits at once means an edge was missed: kQuadratureInvalid.
constexpr int8_t kQuadratureInvalid = 2;
constexpr int8_t kQuadratureStep[16] = {
    0, +1, -1, kQuadratureInvalid,  //
    -1, 0, kQuadratureInvalid, +1,  //
    +1, kQuadratureInvalid, 0, -1,  //
    kQuadratureInvalid, -1, +1, 0,  //
};

// Counts one encoder; `update` is called from the pin-change interrupt.
struct QuadratureCounter {
  int32_t count = 0;
  uint16_t invalid = 0;  // missed edges (the count may be off by 2 each time)
  uint8_t state = 0;

  void update(uint8_t new_state) {
    const int8_t step = kQuadratureStep[(state << 2) | new_state];
    state = new_state;
    if (step == kQuadratureInvalid) {
      ++invalid;
    } else {
      count += step;
    }
  }
};

struct PidGains {
  float kp;   // duty per (rev/s) of error
  float ki;   // duty per (rev/s * s) of accumulated error
  float kd;   // duty per (rev/s / s), on the measurement (no kick on setpoint steps)
  float kff;  // duty per (rev/s) of setpoint (feedforward)
};

// Gains for the nominal Wild Thumper motor model: K = 8 rev/s at full duty,
// tau = 0.12 s (see the header comment).
constexpr PidGains kDefaultGains = {0.25f, 2.1f, 0.0f, 0.0f};

// Speeds below this (rev/s) with a zero setpoint count as standing still:
// the output is switched off instead of hunting around zero on encoder
// quantisation.
constexpr float kStandstillRevPerS = 0.05f;

class SpeedPid {
 public:
  explicit SpeedPid(const PidGains& gains = kDefaultGains) : gains_(gains) {}

  // One sample: setpoint and measurement in rev/s, dt in s; returns the duty
  // in [-1, 1]. The integral stops accumulating while the output is
  // saturated in the direction of the error (conditional integration).
  float update(float setpoint, float measured, float dt) {
    if (setpoint == 0.0f && measured < kStandstillRevPerS && measured > -kStandstillRevPerS) {
      reset();
      return 0.0f;
    }
    const float error = setpoint - measured;
    const float derivative = has_previous_ ? -(measured - previous_) / dt : 0.0f;
    previous_ = measured;
    has_previous_ = true;
    const float base = gains_.kff * setpoint + gains_.kp * error + gains_.kd * derivative;
    const float candidate = integral_ + gains_.ki * error * dt;
    const float unclamped = base + candidate;
    const bool winding_up = (unclamped > 1.0f && error > 0.0f) || (unclamped < -1.0f && error < 0.0f);
    if (!winding_up) integral_ = candidate;
    return clamp(base + integral_);
  }

  void reset() {
    integral_ = 0.0f;
    has_previous_ = false;
  }

  float integral() const { return integral_; }

 private:
  static float clamp(float u) { return u > 1.0f ? 1.0f : (u < -1.0f ? -1.0f : u); }

  PidGains gains_;
  float integral_ = 0.0f;
  float previous_ = 0.0f;
  bool has_previous_ = false;
};

}  // namespace rm

#endif  // ROBOMAGELLAN_SPEED_CONTROL_H
