// Quadrature decoding, the speed controller on a first-order motor model,
// and the motor board's setpoint handling.
#include <cmath>

#include "../common/motor_board.h"
#include "../common/speed_control.h"
#include "check.h"
#include "fakes.h"

namespace {

// Gray code states in the forward direction.
const uint8_t kGray[4] = {0, 1, 3, 2};

// First-order motor (no-load speed k rev/s at full duty, time constant tau)
// with an x4 encoder: returns the counts of one sample period.
struct MotorModel {
  double k = 7.5, tau = 0.14, speed = 0.0, position = 0.0;
  int64_t counted = 0;
  int32_t step(double duty, double dt) {
    const int substeps = 200;
    for (int i = 0; i < substeps; ++i) {
      speed += (dt / substeps) * (k * duty - speed) / tau;
      position += speed * (dt / substeps) * rm::kEncoderCountsPerRev;
    }
    const int64_t now = int64_t(std::floor(position));
    const int32_t delta = int32_t(now - counted);
    counted = now;
    return delta;
  }
};

struct StepResponse {
  double overshoot;    // fraction of the step
  double settling_s;   // last time outside +-5 %
};

StepResponse step_response(double target, MotorModel motor, rm::PidGains gains = rm::kDefaultGains) {
  rm::SpeedPid pid(gains);
  const double dt = rm::kSpeedSamplePeriodMs * 0.001;
  double duty = 0.0, peak = 0.0, settle = 0.0;
  int32_t counts = 0;
  for (int k = 1; k <= 100; ++k) {
    const float measured = float(counts / (rm::kEncoderCountsPerRev * dt));
    duty = pid.update(float(target), measured, float(dt));
    counts = motor.step(duty, dt);
    peak = std::max(peak, motor.speed);
    if (std::fabs(motor.speed - target) > 0.05 * target) settle = k * dt;
  }
  return {peak / target - 1.0, settle};
}

}  // namespace

TEST(quadrature_counts_both_ways_and_flags_missed_edges) {
  rm::QuadratureCounter q;
  for (int k = 1; k <= 8; ++k) q.update(kGray[k % 4]);
  CHECK_EQ(q.count, int32_t(8));
  for (int k = 7; k >= 0; --k) q.update(kGray[k % 4]);
  CHECK_EQ(q.count, int32_t(0));
  q.update(kGray[2]);  // skipped state 1: both lines changed at once
  CHECK_EQ(q.invalid, uint16_t(1));
  CHECK_EQ(q.count, int32_t(0));
}

TEST(speed_step_settles_fast_without_overshoot_on_the_nominal_motor) {
  MotorModel nominal;
  nominal.k = 8.0;
  nominal.tau = 0.12;
  const StepResponse r = step_response(3.0, nominal);
  CHECK(r.overshoot < 0.05);
  CHECK(r.settling_s <= 0.3);
}

TEST(speed_controller_tolerates_a_slower_weaker_motor) {
  MotorModel weak;
  weak.k = 6.0;
  weak.tau = 0.2;
  const StepResponse r = step_response(3.0, weak);
  CHECK(r.overshoot < 0.10);
  CHECK(r.settling_s <= 0.6);
}

TEST(full_speed_step_saturates_without_windup) {
  MotorModel nominal;
  const StepResponse r = step_response(5.5, nominal);
  CHECK(r.overshoot < 0.05);
  CHECK(r.settling_s <= 0.5);
}

TEST(zero_setpoint_at_standstill_switches_the_output_off) {
  rm::SpeedPid pid;
  CHECK(pid.update(2.0f, 0.0f, 0.02f) > 0.0f);
  CHECK_EQ(pid.update(0.0f, 0.01f, 0.02f), 0.0f);
  CHECK_EQ(pid.integral(), 0.0f);
}

TEST(motor_board_drives_only_with_fresh_setpoints) {
  RecordingSink link;
  rm::MotorBoard board(link);
  board.begin(0);
  CHECK_EQ(board.sample(0, 0, 20).left, int16_t(0));
  CHECK_EQ(board.reason(), rm::kNoCommandYet);
  for (uint8_t b : frame_of({{rm::SETPOINT_LEFT, 2000}, {rm::SETPOINT_RIGHT, -2000}})) board.on_byte(b, 30);
  const rm::MotorDuties d = board.sample(0, 0, 40);
  CHECK(d.left > 0);
  CHECK(d.right < 0);
  CHECK_EQ(board.reason(), rm::kDriving);
  CHECK(board.sample(0, 0, 30 + rm::kMotorSetpointTimeoutMs).left > 0);
  CHECK(!board.tick(30 + rm::kMotorSetpointTimeoutMs));
  CHECK(board.tick(31 + rm::kMotorSetpointTimeoutMs));  // the loop pass that sees the timeout switches off
  CHECK_EQ(board.duties().left, int16_t(0));
  CHECK(!board.tick(32 + rm::kMotorSetpointTimeoutMs));  // once
  const rm::MotorDuties late = board.sample(0, 0, 40 + rm::kMotorSetpointTimeoutMs);
  CHECK_EQ(late.left, int16_t(0));
  CHECK_EQ(late.right, int16_t(0));
  CHECK_EQ(board.reason(), rm::kSetpointTimeout);
  board.tick(200);
  CHECK_EQ(last_value(link.bytes, rm::MOTOR_STOP_REASON), int64_t(rm::kSetpointTimeout));
}

TEST(motor_board_stops_when_one_sides_setpoints_go_stale_while_the_others_keep_coming) {
  // The setpoints arrive in one frame on the real link, but each side has its own age: a frame that
  // carries only one (a damaged or a buggy sender) must not keep the other side's wheel driving.
  for (const uint8_t fresh_id : {uint8_t(rm::SETPOINT_LEFT), uint8_t(rm::SETPOINT_RIGHT)}) {
    RecordingSink link;
    rm::MotorBoard board(link);
    board.begin(0);
    for (uint8_t b : frame_of({{rm::SETPOINT_LEFT, 2000}, {rm::SETPOINT_RIGHT, 2000}})) board.on_byte(b, 10);
    CHECK(board.sample(0, 0, 20).left > 0);
    uint32_t now = 10;
    uint8_t seq = 1;
    while (now < 10 + rm::kMotorSetpointTimeoutMs) {  // only one side's setpoint, every 20 ms
      now += 20;
      for (uint8_t b : frame_of({{fresh_id, 2000}}, seq++)) board.on_byte(b, now);
      board.tick(now);
    }
    now += 20;
    for (uint8_t b : frame_of({{fresh_id, 2000}}, seq++)) board.on_byte(b, now);
    board.tick(now);
    CHECK_EQ(board.reason(), rm::kSetpointTimeout);
    const rm::MotorDuties d = board.sample(0, 0, now);
    CHECK_EQ(d.left, int16_t(0));
    CHECK_EQ(d.right, int16_t(0));
  }
}

TEST(motor_board_does_not_drive_on_one_sides_setpoint_before_the_other_has_ever_come) {
  // Until both sides have been commanded once the board has no command: one side's setpoint alone (the
  // other lost in a damaged frame) must not drive that wheel, whichever side it is.
  for (const uint8_t only_id : {uint8_t(rm::SETPOINT_LEFT), uint8_t(rm::SETPOINT_RIGHT)}) {
    RecordingSink link;
    rm::MotorBoard board(link);
    board.begin(0);
    for (uint8_t b : frame_of({{only_id, 2000}})) board.on_byte(b, 10);
    board.tick(20);
    CHECK_EQ(board.reason(), rm::kNoCommandYet);
    const rm::MotorDuties d = board.sample(0, 0, 20);
    CHECK_EQ(d.left, int16_t(0));
    CHECK_EQ(d.right, int16_t(0));
  }
}

TEST(motor_board_reports_measured_speed_and_clamps_wild_setpoints) {
  RecordingSink link;
  rm::MotorBoard board(link);
  for (uint8_t b : frame_of({{rm::SETPOINT_LEFT, 50000}, {rm::SETPOINT_RIGHT, 0}})) board.on_byte(b, 0);
  CHECK_EQ(board.link.counters.out_of_range, uint32_t(1));
  const int32_t counts = int32_t(std::lround(2.5 * rm::kEncoderCountsPerRev * 0.02));  // 2.5 rev/s
  board.sample(counts, 0, 20);
  CHECK_NEAR(double(last_value(link.bytes, rm::MEASURED_LEFT)), 2500.0, 20.0);
  CHECK(last_value(link.bytes, rm::DUTY_LEFT) > 0);
  CHECK(last_value(link.bytes, rm::DUTY_LEFT) <= 1000);
}

TEST(motor_board_reports_its_status_every_status_period_and_its_counters_every_counters_period) {
  // config.h: the status (heartbeat, stop reason) every kStatusPeriodMs, the counters every
  // kCountersPeriodMs - the sensor board judges the motor link by that heartbeat; more often only when
  // the reason changes. Ticked every millisecond for three seconds with nothing changing.
  RecordingSink link;
  rm::MotorBoard board(link);
  board.begin(0);
  std::vector<uint32_t> status_at, counters_at;
  for (uint32_t now = 1; now <= 3000; ++now) {
    const size_t before = link.bytes.size();
    board.tick(now);
    const std::vector<uint8_t> sent(link.bytes.begin() + long(before), link.bytes.end());
    for (const auto& d : decode_datums(sent)) {
      if (d.id == rm::HEARTBEAT_MOTOR) status_at.push_back(now);
      if (d.id == rm::MOTOR_RX_FRAMES) counters_at.push_back(now);
    }
  }
  CHECK(status_at.size() >= 29);
  for (size_t k = 1; k < status_at.size(); ++k) CHECK_EQ(status_at[k] - status_at[k - 1], uint32_t(rm::kStatusPeriodMs));
  CHECK_EQ(counters_at.size(), size_t(3));
  for (size_t k = 0; k < counters_at.size(); ++k) CHECK_EQ(counters_at[k], uint32_t((k + 1) * rm::kCountersPeriodMs));
}
