// Non-blocking sonar timing for the 11 HC-SR04-style range sensors.
//
// The original firmware used NewPing's blocking ping_cm(): the loop stood
// still for up to 12 ms per sensor. Here a pair of sonars is triggered at
// the start of each slot, their echo edges are time-stamped by pin-change
// interrupts (EchoCapture::edge), and the loop picks up finished
// measurements whenever it passes. Pairs as on the original robot - (1,11),
// (2,10), (3,9), (4,8), (5,7), (6) - so that the two sonars of a pair look
// far apart and do not hear each other.
#ifndef ROBOMAGELLAN_SONAR_H
#define ROBOMAGELLAN_SONAR_H

#include <stdint.h>

#include "config.h"

namespace rm {

constexpr uint8_t kSonarCount = 11;
constexpr uint8_t kSonarGroups = 6;
// Bit k is sonar k + 1 (US1 = bit 0, the rightmost).
constexpr uint16_t kSonarGroupMask[kSonarGroups] = {
    (1u << 0) | (1u << 10), (1u << 1) | (1u << 9), (1u << 2) | (1u << 8),
    (1u << 3) | (1u << 7),  (1u << 4) | (1u << 6), (1u << 5),
};

constexpr int32_t kNoEcho = -1;

// Echo pulse width (round trip) to distance in mm; kNoEcho beyond range.
inline int32_t echo_to_mm(uint32_t width_us) {
  if (width_us > kSonarMaxEchoUs) return kNoEcho;
  const int32_t mm = int32_t((uint64_t(width_us) * kSonarSpeedOfSoundMmPerS + 1000000) / 2000000);
  return mm > kSonarMaxRangeMm ? kNoEcho : mm;
}

// Echo edges of the sonars in flight. edge() runs in interrupt context; the
// loop reads `done` and `width_us` with interrupts off.
struct EchoCapture {
  volatile uint16_t armed = 0;  // waiting for their echo
  volatile uint16_t risen = 0;  // echo line went high
  volatile uint16_t done = 0;   // echo complete, width_us valid
  volatile uint32_t rise_us[kSonarCount] = {};
  volatile uint32_t width_us[kSonarCount] = {};

  void arm(uint16_t mask) {
    armed = mask;
    risen = 0;
    done = 0;
  }

  void edge(uint8_t index, bool high, uint32_t now_us) {
    const uint16_t bit = uint16_t(1u << index);
    if (!(armed & bit)) return;
    if (high) {
      rise_us[index] = now_us;
      risen = risen | bit;
    } else if (risen & bit) {
      width_us[index] = now_us - rise_us[index];
      done = done | bit;
      armed = armed & uint16_t(~bit);
    }
  }
};

// The second sonar of a pair is triggered this long after the first, so
// that their echo edges never arrive together: two interrupts at once would
// delay one time stamp by the other's handler (about 30 us, 5 mm).
constexpr uint32_t kSonarStaggerUs = 300;

// Which pair fires when: a slot per pair, the pair's lower-numbered sonar at
// the slot's start and the other kSonarStaggerUs later.
class SonarSequencer {
 public:
  // True when the current slot is over (or none has started yet).
  bool slot_over(uint32_t now_us) const { return !started_ || uint32_t(now_us - slot_start_us_) >= kSonarSlotUs; }

  // Start the next slot; returns the mask of the pair it measures.
  uint16_t next_slot(uint32_t now_us) {
    if (started_) group_ = uint8_t((group_ + 1) % kSonarGroups);
    started_ = true;
    slot_start_us_ = now_us;
    pending_ = kSonarGroupMask[group_];
    return pending_;
  }

  // The sonars whose trigger pulse is due now (each is returned once).
  uint16_t due_triggers(uint32_t now_us) {
    if (!pending_) return 0;
    const uint16_t first = uint16_t(pending_ & uint16_t(-int16_t(pending_)));  // lowest set bit
    uint16_t due = (pending_ == kSonarGroupMask[group_]) ? first : 0;
    if (uint32_t(now_us - slot_start_us_) >= kSonarStaggerUs) due = pending_;
    pending_ = uint16_t(pending_ & ~due);
    return due;
  }

  uint16_t current_mask() const { return started_ ? kSonarGroupMask[group_] : 0; }

 private:
  bool started_ = false;
  uint8_t group_ = 0;
  uint16_t pending_ = 0;
  uint32_t slot_start_us_ = 0;
};

}  // namespace rm

#endif  // ROBOMAGELLAN_SONAR_H
