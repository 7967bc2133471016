// One end of a serial link: the frame decoder for what arrives, a frame
// writer for what leaves, the checks every received datum goes through, and
// the counters the boards report. The byte transport is a `Sink`, so the
// same code runs over HardwareSerial on the boards and over a buffer in the
// host tests.
#ifndef ROBOMAGELLAN_LINK_H
#define ROBOMAGELLAN_LINK_H

#include <stddef.h>
#include <stdint.h>

#include "protocol.h"

namespace rm {

class Sink {
 public:
  // Bytes that can be written now without blocking.
  virtual size_t room() const = 0;
  virtual void write(const uint8_t* data, size_t length) = 0;
};

enum class DatumCheck : uint8_t {
  kAccepted,    // use the value
  kClamped,     // a setpoint beyond the limit: use the clamped value, count it
  kUnexpected,  // unknown identifier, or not carried by this link: ignore, count it
  kOutOfRange,  // outside its range: ignore, count it
};

// Counters of one link, as reported in the *_RX_* / *_TX_DROPPED datums.
struct LinkCounters {
  uint32_t unexpected_ids = 0;
  uint32_t out_of_range = 0;  // includes clamped setpoints
  uint32_t tx_dropped = 0;    // frames not sent because the transmit buffer was full
};

class Link {
 public:
  // `incoming` is the LinkMask bit of the direction this end receives.
  Link(Sink& sink, uint8_t incoming) : sink_(sink), incoming_(incoming) {}

  // Feed one received byte; true when a valid frame is ready in decoder().
  bool push(uint8_t byte) { return decoder_.push(byte); }
  const FrameDecoder& decoder() const { return decoder_; }

  // Validate a datum of the frame just decoded; `value` gets the value to
  // use (clamped for setpoints) when the result is kAccepted or kClamped.
  DatumCheck check(const Datum& datum, int32_t* value) {
    DatumInfo info{};
    if (!datum_info(datum.id, &info) || !(info.links & incoming_)) {
      ++counters.unexpected_ids;
      return DatumCheck::kUnexpected;
    }
    if (datum.value >= info.minimum && datum.value <= info.maximum) {
      *value = int32_t(datum.value);
      return DatumCheck::kAccepted;
    }
    ++counters.out_of_range;
    if (datum.id == SETPOINT_LEFT || datum.id == SETPOINT_RIGHT) {
      *value = datum.value > info.maximum ? info.maximum : info.minimum;
      return DatumCheck::kClamped;
    }
    return DatumCheck::kOutOfRange;
  }

  // Queue a datum for the frame being built (sent when full or on send()).
  void add(uint8_t id, int64_t value) {
    if (!writer_.add(id, value)) {
      send();
      writer_.add(id, value);
    }
  }

  // Send the frame being built, whole or not at all: a frame that does not
  // fit in the transmit buffer is dropped and counted, never blocking the
  // loop (the next periodic frame carries fresh values).
  void send() {
    if (writer_.count() == 0) return;
    if (sink_.room() < writer_.pending_length()) {
      uint8_t scratch[kMaxFrame];
      writer_.finish(scratch);  // uses up the sequence number: the receiver sees the gap
      ++counters.tx_dropped;
      return;
    }
    uint8_t frame[kMaxFrame];
    const size_t length = writer_.finish(frame);
    sink_.write(frame, length);
  }

  // A lone 0x00: ends whatever partial frame the other end holds (sent at boot).
  void flush_line() {
    const uint8_t zero = 0;
    if (sink_.room() > 0) sink_.write(&zero, 1);
  }

  LinkCounters counters;

 private:
  Sink& sink_;
  uint8_t incoming_;
  FrameDecoder decoder_;
  FrameWriter writer_;
};

}  // namespace rm

#endif  // ROBOMAGELLAN_LINK_H
