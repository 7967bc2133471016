// Test doubles: a byte sink that records what a board sends, and helpers to
// decode it with the real decoder.
#ifndef ROBOMAGELLAN_FAKES_H
#define ROBOMAGELLAN_FAKES_H

#include <cstdint>
#include <vector>

#include "../common/link.h"
#include "../common/protocol.h"

struct RecordingSink : rm::Sink {
  std::vector<uint8_t> bytes;
  size_t capacity = 1u << 20;
  size_t room() const override { return capacity; }
  void write(const uint8_t* data, size_t length) override { bytes.insert(bytes.end(), data, data + length); }
};

// Every datum in `bytes`, in order; `frames` gets the number of valid frames.
inline std::vector<rm::Datum> decode_datums(const std::vector<uint8_t>& bytes, int* frames = nullptr) {
  rm::FrameDecoder decoder;
  std::vector<rm::Datum> out;
  for (uint8_t b : bytes) {
    if (!decoder.push(b)) continue;
    for (uint8_t i = 0; i < decoder.count(); ++i) out.push_back(decoder.datum(i));
  }
  if (frames) *frames = int(decoder.counters.frames);
  return out;
}

// The last value of datum `id` in `bytes` (or `missing`).
inline int64_t last_value(const std::vector<uint8_t>& bytes, uint8_t id, int64_t missing = -999999) {
  int64_t value = missing;
  for (const auto& d : decode_datums(bytes))
    if (d.id == id) value = d.value;
  return value;
}

inline std::vector<uint8_t> frame_of(std::initializer_list<rm::Datum> datums, uint8_t seq = 0) {
  rm::FrameWriter writer;
  uint8_t scratch[rm::kMaxFrame];
  for (uint8_t k = 0; k < seq; ++k) {
    writer.add(rm::HEARTBEAT_PI, 0);
    writer.finish(scratch);
  }
  for (const auto& d : datums) writer.add(d.id, d.value);
  const size_t n = writer.finish(scratch);
  return std::vector<uint8_t>(scratch, scratch + n);
}

#endif  // ROBOMAGELLAN_FAKES_H
