// Sonar timing: distances, no-echo cases, the firing order.
#include "../common/sonar.h"
#include "check.h"

TEST(echo_width_converts_at_the_speed_of_sound) {
  CHECK_EQ(rm::echo_to_mm(5831), int32_t(1000));  // 1 m: 2 m round trip / 343 m/s
  CHECK_EQ(rm::echo_to_mm(0), int32_t(0));
  CHECK_EQ(rm::echo_to_mm(rm::kSonarMaxEchoUs + 1), rm::kNoEcho);
  CHECK_EQ(rm::echo_to_mm(38000), rm::kNoEcho);  // the sensor's own "nothing heard" pulse
}

TEST(capture_times_only_the_armed_sonars) {
  rm::EchoCapture c;
  c.arm((1u << 0) | (1u << 10));
  c.edge(3, true, 100);  // not fired: ignored
  c.edge(3, false, 900);
  c.edge(0, true, 1000);
  c.edge(0, false, 6831);
  c.edge(10, false, 500);  // a falling edge before any rise: ignored
  CHECK_EQ(c.done, uint16_t(1u << 0));
  CHECK_EQ(c.width_us[0], uint32_t(5831));
  c.edge(0, true, 7000);  // a second echo after completion is ignored
  CHECK_EQ(c.width_us[0], uint32_t(5831));
}

TEST(the_second_sonar_of_a_pair_fires_after_the_stagger) {
  rm::SonarSequencer s;
  s.next_slot(1000);
  CHECK_EQ(s.due_triggers(1000), uint16_t(1u << 0));
  CHECK_EQ(s.due_triggers(1100), uint16_t(0));
  CHECK_EQ(s.due_triggers(1000 + rm::kSonarStaggerUs), uint16_t(1u << 10));
  CHECK_EQ(s.due_triggers(5000), uint16_t(0));
  s.next_slot(1000 + rm::kSonarSlotUs);
  CHECK_EQ(s.due_triggers(99999), uint16_t((1u << 1) | (1u << 9)));  // a late loop fires both at once
  for (int k = 0; k < 4; ++k) s.next_slot(0);
  CHECK_EQ(s.current_mask(), uint16_t(1u << 5));  // US6 alone
  CHECK_EQ(s.due_triggers(0), uint16_t(1u << 5));
}

TEST(pairs_fire_in_the_original_order_one_slot_each) {
  rm::SonarSequencer s;
  CHECK(s.slot_over(0));
  CHECK_EQ(s.next_slot(0), uint16_t((1u << 0) | (1u << 10)));
  CHECK(!s.slot_over(rm::kSonarSlotUs - 1));
  CHECK(s.slot_over(rm::kSonarSlotUs));
  CHECK_EQ(s.next_slot(rm::kSonarSlotUs), uint16_t((1u << 1) | (1u << 9)));
  uint16_t all = 0;
  for (int k = 0; k < rm::kSonarGroups; ++k) all |= s.next_slot(0);
  CHECK_EQ(all, uint16_t(0x7FF));
}
