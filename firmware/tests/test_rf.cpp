// RF remote decoding, manual mixing and the drive gate.
#include "../common/rf_logic.h"
#include "check.h"

namespace {

struct Remote {
  rm::RcChannel ch[3];
  void pulses(uint16_t mode_us, uint16_t trigger_us, uint16_t steering_us, uint32_t now_ms) {
    rm::accept_rc_pulse(ch[0], mode_us, now_ms);
    rm::accept_rc_pulse(ch[1], trigger_us, now_ms);
    rm::accept_rc_pulse(ch[2], steering_us, now_ms);
  }
};

rm::PiCommand fresh_pi(uint32_t now_ms, int32_t left, int32_t right) {
  rm::PiCommand pi;
  pi.heartbeat_seen = pi.left_seen = pi.right_seen = true;
  pi.heartbeat_ms = pi.left_ms = pi.right_ms = now_ms;
  pi.left = left;
  pi.right = right;
  return pi;
}

}  // namespace

TEST(no_pulses_means_no_signal) {
  Remote r;
  const rm::RfState rf = rm::rf_state(r.ch, 1000);
  CHECK(!rf.signal);
  CHECK_EQ(rm::rf_mode_value(rf), uint8_t(rm::kRfNoSignal));
}

TEST(mode_and_trigger_thresholds_follow_the_original) {
  Remote r;
  r.pulses(1000, 1900, 1500, 100);
  rm::RfState rf = rm::rf_state(r.ch, 110);
  CHECK(rf.signal && !rf.manual && rf.trigger);
  r.pulses(1600, 1799, 1500, 120);
  rf = rm::rf_state(r.ch, 130);
  CHECK(rf.manual && !rf.trigger);
}

TEST(rc_pulse_limits_and_mode_and_trigger_thresholds_hold_at_their_exact_values) {
  // config.h: a pulse from kRcMinValidUs to kRcMaxValidUs is valid (both included); channel 1 above
  // kRcManualAboveUs is manual (at it: autonomous); channel 2 at or above kRcTriggerHeldUs holds the dead-man.
  rm::RcChannel ch;
  CHECK(rm::accept_rc_pulse(ch, rm::kRcMinValidUs, 10));
  CHECK(ch.seen && ch.width_us == rm::kRcMinValidUs && ch.stamp_ms == 10);
  CHECK(rm::accept_rc_pulse(ch, rm::kRcMaxValidUs, 20));
  CHECK_EQ(ch.width_us, rm::kRcMaxValidUs);
  CHECK(!rm::accept_rc_pulse(ch, rm::kRcMinValidUs - 1, 30));
  CHECK(!rm::accept_rc_pulse(ch, rm::kRcMaxValidUs + 1, 30));
  CHECK(ch.width_us == rm::kRcMaxValidUs && ch.stamp_ms == 20);  // refused pulses change nothing
  Remote r;
  r.pulses(rm::kRcManualAboveUs, rm::kRcTriggerHeldUs, 1500, 100);
  rm::RfState rf = rm::rf_state(r.ch, 110);
  CHECK(rf.signal && !rf.manual && rf.trigger);
  r.pulses(rm::kRcManualAboveUs + 1, rm::kRcTriggerHeldUs - 1, 1500, 120);
  rf = rm::rf_state(r.ch, 130);
  CHECK(rf.signal && rf.manual && !rf.trigger);
}

TEST(glitch_pulses_are_refused_and_the_signal_times_out) {
  Remote r;
  r.pulses(1000, 1900, 1500, 0);
  CHECK(!rm::accept_rc_pulse(r.ch[1], 300, 50));    // too short
  CHECK(!rm::accept_rc_pulse(r.ch[1], 2500, 50));   // too long
  CHECK_EQ(r.ch[1].width_us, uint16_t(1900));
  CHECK(rm::rf_state(r.ch, rm::kRcTimeoutMs).signal);
  CHECK(!rm::rf_state(r.ch, rm::kRcTimeoutMs + 1).signal);
}

TEST(stick_axis_has_a_deadband_and_saturates) {
  CHECK_EQ(rm::rc_axis_permille(1500), 0);
  CHECK_EQ(rm::rc_axis_permille(1500 + rm::kRcDeadbandUs - 1), 0);
  CHECK_EQ(rm::rc_axis_permille(1500 + rm::kRcSpanUs), 1000);
  CHECK_EQ(rm::rc_axis_permille(2100), 1000);
  CHECK_EQ(rm::rc_axis_permille(1500 - rm::kRcSpanUs), -1000);
  const int32_t half = rm::rc_axis_permille(1500 + rm::kRcDeadbandUs + (rm::kRcSpanUs - rm::kRcDeadbandUs) / 2);
  CHECK_EQ(half, 500);
}

TEST(manual_mixing_turns_and_never_exceeds_the_manual_limit) {
  rm::WheelSetpoints w = rm::manual_setpoints(1900, 1500);  // full throttle, straight
  CHECK_EQ(w.left, rm::kManualMaxMrev);
  CHECK_EQ(w.right, rm::kManualMaxMrev);
  w = rm::manual_setpoints(1900, 1900);  // full throttle, full right
  CHECK_EQ(w.left, rm::kManualMaxMrev);
  CHECK_EQ(w.right, 0);
  w = rm::manual_setpoints(1500, 1100);  // spin left on the spot
  CHECK_EQ(w.left, -rm::kManualMaxMrev);
  CHECK_EQ(w.right, rm::kManualMaxMrev);
  w = rm::manual_setpoints(1500, 1500);
  CHECK_EQ(w.left, 0);
  CHECK_EQ(w.right, 0);
}

TEST(gate_passes_the_pi_only_in_autonomous_mode_with_the_trigger_held) {
  Remote r;
  r.pulses(1000, 1900, 1500, 1000);
  const rm::PiCommand pi = fresh_pi(1000, 1200, -800);
  rm::GateDecision d = rm::drive_gate(rm::rf_state(r.ch, 1010), r.ch, pi, 1010);
  CHECK_EQ(d.reason, rm::kDriving);
  CHECK_EQ(d.wheels.left, 1200);
  CHECK_EQ(d.wheels.right, -800);

  r.pulses(1000, 1500, 1500, 1010);  // trigger released
  d = rm::drive_gate(rm::rf_state(r.ch, 1012), r.ch, pi, 1012);
  CHECK_EQ(d.reason, rm::kTriggerReleased);
  CHECK_EQ(d.wheels.left, 0);
  CHECK_EQ(d.wheels.right, 0);

  r.pulses(1900, 1900, 1500, 1012);  // manual: the sticks drive, the Pi is ignored
  d = rm::drive_gate(rm::rf_state(r.ch, 1014), r.ch, pi, 1014);
  CHECK_EQ(d.reason, rm::kManualMode);
  CHECK_EQ(d.wheels.left, rm::manual_setpoints(1900, 1500).left);
}

TEST(gate_stops_on_heartbeat_loss_stale_setpoints_and_rc_loss) {
  Remote r;
  r.pulses(1000, 1900, 1500, 1000);
  rm::PiCommand pi = fresh_pi(1000, 1000, 1000);
  pi.heartbeat_ms = 1000 - rm::kHeartbeatTimeoutMs - 1;
  CHECK_EQ(rm::drive_gate(rm::rf_state(r.ch, 1000), r.ch, pi, 1000).reason, rm::kHeartbeatLost);

  pi = fresh_pi(1000, 1000, 1000);
  pi.right_ms = 1000 - rm::kSetpointTimeoutMs - 1;
  CHECK_EQ(rm::drive_gate(rm::rf_state(r.ch, 1000), r.ch, pi, 1000).reason, rm::kSetpointTimeout);

  pi = fresh_pi(1000, 1000, 1000);
  rm::PiCommand never;
  CHECK_EQ(rm::drive_gate(rm::rf_state(r.ch, 1000), r.ch, never, 1000).reason, rm::kNoCommandYet);

  const uint32_t later = 1000 + rm::kRcTimeoutMs + 1;
  pi = fresh_pi(later, 1000, 1000);
  const rm::GateDecision d = rm::drive_gate(rm::rf_state(r.ch, later), r.ch, pi, later);
  CHECK_EQ(d.reason, rm::kRfSignalLost);
  CHECK_EQ(d.wheels.left, 0);
}

TEST(freshness_survives_the_millis_wrap) {
  CHECK(rm::fresh(5u, 0xFFFFFFF0u, 80));
  CHECK(!rm::fresh(100u, 0xFFFFFFF0u, 80));
}

TEST(gate_does_not_drive_on_one_sides_setpoint_before_the_other_has_ever_come) {
  // The heartbeat flows and one side has been commanded, the other never (its setpoint lost): no command.
  Remote r;
  r.pulses(1000, 1900, 1500, 1000);
  for (int side = 0; side < 2; ++side) {
    rm::PiCommand pi = fresh_pi(1000, 1000, 1000);
    (side == 0 ? pi.left_seen : pi.right_seen) = false;
    const rm::GateDecision d = rm::drive_gate(rm::rf_state(r.ch, 1000), r.ch, pi, 1000);
    CHECK_EQ(d.reason, rm::kNoCommandYet);
    CHECK_EQ(d.wheels.left, 0);
    CHECK_EQ(d.wheels.right, 0);
  }
}
