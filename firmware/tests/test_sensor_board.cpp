// The sensor board's behaviour, driven through its byte interface.
#include "../common/sensor_board.h"
#include "check.h"
#include "fakes.h"

namespace {

struct Bench {
  RecordingSink pi, motor;
  rm::SensorBoard board{pi, motor};
  uint32_t now = 0;

  void send_from_pi(std::initializer_list<rm::Datum> datums) {
    for (uint8_t b : frame_of(datums, pi_seq++)) board.on_pi_byte(b, now);
  }
  void send_from_motor(std::initializer_list<rm::Datum> datums) {
    for (uint8_t b : frame_of(datums)) board.on_motor_byte(b, now);
  }
  void rc(uint16_t mode, uint16_t trigger, uint16_t steering) {
    board.on_rc_pulse(0, mode, now);
    board.on_rc_pulse(1, trigger, now);
    board.on_rc_pulse(2, steering, now);
  }
  // Advance time in 1 ms loop passes, the Pi and the remote doing their part.
  void run(uint32_t ms, bool heartbeat, uint16_t trigger = 1900) {
    for (uint32_t k = 0; k < ms; ++k) {
      ++now;
      if (now % 20 == 0) {
        rc(1000, trigger, 1500);
        if (heartbeat) send_from_pi({{rm::HEARTBEAT_PI, now}, {rm::SETPOINT_LEFT, 1500}, {rm::SETPOINT_RIGHT, 1400}});
      }
      board.tick(now);
    }
  }
  uint8_t pi_seq = 0;
};

// Time (ms) of the first forwarded zero pair after `from`, found by replaying
// the motor link one frame at a time.
struct Forwarded {
  int64_t left, right;
};

std::vector<Forwarded> forwarded(const std::vector<uint8_t>& bytes) {
  std::vector<Forwarded> out;
  int64_t left = 0;
  for (const auto& d : decode_datums(bytes)) {
    if (d.id == rm::SETPOINT_LEFT) left = d.value;
    if (d.id == rm::SETPOINT_RIGHT) out.push_back({left, d.value});
  }
  return out;
}

}  // namespace

TEST(boot_sends_zero_setpoints_and_the_firmware_version) {
  Bench b;
  b.board.begin(0);
  b.board.tick(1);
  const auto f = forwarded(b.motor.bytes);
  CHECK(!f.empty() && f[0].left == 0 && f[0].right == 0);
  CHECK_EQ(last_value(b.pi.bytes, rm::FIRMWARE_VERSION), int64_t(rm::firmware_version(rm::kSensorBoard, 1, 0)));
  CHECK_EQ(last_value(b.pi.bytes, rm::SENSOR_STOP_REASON), int64_t(rm::kRfSignalLost));
}

TEST(pi_setpoints_are_forwarded_while_the_trigger_is_held) {
  Bench b;
  b.run(200, true);
  const auto f = forwarded(b.motor.bytes);
  CHECK(f.size() >= 9);
  CHECK_EQ(f.back().left, int64_t(1500));
  CHECK_EQ(f.back().right, int64_t(1400));
  CHECK_EQ(b.board.decision().reason, rm::kDriving);
  CHECK_EQ(last_value(b.pi.bytes, rm::SENSOR_STOP_REASON), int64_t(rm::kDriving));
}

TEST(a_missing_heartbeat_stops_the_motors_within_the_timeout) {
  Bench b;
  b.run(200, true);
  const uint32_t last_heartbeat = b.now - b.now % 20;
  b.motor.bytes.clear();
  uint32_t stopped_at = 0;
  for (int k = 0; k < 200 && !stopped_at; ++k) {
    b.run(1, false);
    const auto f = forwarded(b.motor.bytes);
    if (!f.empty() && f.back().left == 0 && f.back().right == 0) stopped_at = b.now;
  }
  CHECK(stopped_at != 0);
  CHECK(stopped_at - last_heartbeat <= rm::kHeartbeatTimeoutMs + 1);
  CHECK_EQ(b.board.decision().reason, rm::kHeartbeatLost);
}

TEST(releasing_the_trigger_stops_the_motors_in_the_same_pass) {
  Bench b;
  b.run(200, true);
  b.rc(1000, 1500, 1500);  // trigger let go
  b.motor.bytes.clear();
  b.board.tick(b.now);
  const auto f = forwarded(b.motor.bytes);
  CHECK_EQ(f.size(), size_t(1));
  CHECK(f[0].left == 0 && f[0].right == 0);
  CHECK_EQ(last_value(b.pi.bytes, rm::SENSOR_STOP_REASON), int64_t(rm::kTriggerReleased));
}

TEST(setpoints_beyond_the_limit_are_clamped_and_counted) {
  Bench b;
  b.run(100, true);
  b.send_from_pi({{rm::HEARTBEAT_PI, 1}, {rm::SETPOINT_LEFT, 999999}, {rm::SETPOINT_RIGHT, -7000}});
  b.board.tick(b.now);
  const auto f = forwarded(b.motor.bytes);
  CHECK_EQ(f.back().left, int64_t(rm::kMaxSetpointMrev));
  CHECK_EQ(f.back().right, int64_t(-rm::kMaxSetpointMrev));
  CHECK_EQ(b.board.pi_link.counters.out_of_range, uint32_t(2));
}

TEST(unknown_and_misdirected_ids_are_counted_and_ignored) {
  Bench b;
  b.send_from_pi({{0x7F, 1}, {rm::SONAR_3, 100}, {rm::HEARTBEAT_PI, 5}});
  CHECK_EQ(b.board.pi_link.counters.unexpected_ids, uint32_t(2));
  b.now = 2000;
  b.board.tick(b.now);  // counters go out every second
  CHECK_EQ(last_value(b.pi.bytes, rm::PI_RX_UNKNOWN_IDS), int64_t(2));
  CHECK_EQ(last_value(b.pi.bytes, rm::PI_RX_FRAMES), int64_t(1));
}

TEST(echo_requests_are_answered_at_once) {
  Bench b;
  b.send_from_pi({{rm::ECHO_REQUEST, -12345}});
  CHECK_EQ(last_value(b.pi.bytes, rm::ECHO_REPLY), int64_t(-12345));
}

TEST(motor_board_datums_are_relayed_and_its_heartbeat_tracked) {
  Bench b;
  b.now = 10;
  b.send_from_motor({{rm::HEARTBEAT_MOTOR, 5}, {rm::MEASURED_LEFT, 2500}, {rm::SETPOINT_LEFT, 100}});
  CHECK_EQ(last_value(b.pi.bytes, rm::MEASURED_LEFT), int64_t(2500));
  CHECK_EQ(last_value(b.pi.bytes, rm::SETPOINT_LEFT), int64_t(-999999));  // not relayed: wrong direction
  CHECK_EQ(b.board.motor_link.counters.unexpected_ids, uint32_t(1));
  CHECK(b.board.motor_link_ok(10 + rm::kMotorLinkTimeoutMs));
  CHECK(!b.board.motor_link_ok(11 + rm::kMotorLinkTimeoutMs));
}

TEST(buttons_are_debounced) {
  Bench b;
  b.board.on_inputs(false, true, false);  // a single bouncing sample
  b.board.on_inputs(false, false, false);
  for (int k = 0; k < rm::kDebounceSamples; ++k) b.board.on_inputs(true, false, true);
  b.board.tick(1);
  CHECK_EQ(last_value(b.pi.bytes, rm::BUMPER), int64_t(1));
  CHECK_EQ(last_value(b.pi.bytes, rm::BUTTONS), int64_t(rm::kButtonBlack));
}

TEST(a_full_transmit_buffer_drops_whole_frames_and_counts_them) {
  Bench b;
  b.motor.capacity = 10;  // smaller than any frame
  b.run(100, true);
  CHECK(b.motor.bytes.empty());
  CHECK(b.board.motor_link.counters.tx_dropped >= 5);
}

TEST(sonar_readings_go_to_the_pi) {
  Bench b;
  b.board.on_sonar(2, 1234);
  b.board.on_sonar(8, rm::kNoEcho);
  b.board.tick(1);
  CHECK_EQ(last_value(b.pi.bytes, rm::SONAR_3), int64_t(1234));
  CHECK_EQ(last_value(b.pi.bytes, rm::SONAR_9), int64_t(-1));
}
