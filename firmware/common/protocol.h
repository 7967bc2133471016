// The serial protocol between the Raspberry Pi, the sensor board and the
// motor board: the thesis's datum (1-byte identifier + 8-byte value) carried
// in COBS frames protected by a CRC-16.
//
// Frame on the wire (docs/hardware.md has the full table):
//
//   COBS( seq | datum * N | crc16 ) 0x00
//
//   seq     1 byte, incremented by the sender for every frame (lost frames
//           show as gaps)
//   datum   1 byte identifier + 8 bytes value, a signed 64-bit integer,
//           little-endian; each identifier fixes the unit (mm, milli-rev/s,
//           microseconds ...). Integers, because `double` is 32-bit on AVR:
//           fixed point keeps every value exact on both sides.
//   N       1 .. kMaxDatums
//   crc16   CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) of seq and the
//           datums, most significant byte first
//
// COBS removes every 0x00 from the frame, so 0x00 only ever marks a frame's
// end: a damaged frame is dropped (and counted) and the stream is back in
// step at the next 0x00. The original robot's stream had no framing, so one
// lost byte misaligned it for good.
//
// Header-only, no dynamic allocation, no library beyond the C headers: the
// same file compiles with avr-g++ in the sketches and with g++ in the host
// tests. The Python twin is robomagellan/hardware/protocol.py; the shared
// vectors in firmware/tests/protocol_vectors.txt keep them byte-compatible.
#ifndef ROBOMAGELLAN_PROTOCOL_H
#define ROBOMAGELLAN_PROTOCOL_H

#include <stddef.h>
#include <stdint.h>

namespace rm {

constexpr uint8_t kProtocolVersion = 1;
constexpr size_t kDatumSize = 9;
constexpr size_t kMaxDatums = 16;
// seq + datums + crc, before COBS
constexpr size_t kMaxPayload = 1 + kMaxDatums * kDatumSize + 2;
// COBS adds one byte per started 254-byte block
constexpr size_t kMaxEncoded = kMaxPayload + kMaxPayload / 254 + 1;
// with the 0x00 delimiter
constexpr size_t kMaxFrame = kMaxEncoded + 1;

// Which links may carry a datum (a datum arriving on any other link is
// counted as unexpected and ignored).
enum LinkMask : uint8_t {
  kPiToSensor = 1 << 0,     // Raspberry Pi -> sensor board (USB serial)
  kSensorToPi = 1 << 1,     // sensor board -> Raspberry Pi
  kSensorToMotor = 1 << 2,  // sensor board -> motor board (UART2)
  kMotorToSensor = 1 << 3,  // motor board -> sensor board, relayed to the Pi
};

// The identifier table: X(id, NAME, unit, minimum, maximum, links).
// Every value currently defined fits in 32 bits; values outside
// [minimum, maximum] are out of range (wheel setpoints are clamped and
// counted, anything else is dropped and counted). Parsed by
// tests/hardware/test_protocol_table.py to keep the Python table identical.
#define RM_DATUMS(X)                                                                     \
  X(0x00, SETPOINT_LEFT, "mrev/s", -5500, 5500, kPiToSensor | kSensorToMotor)            \
  X(0x01, SETPOINT_RIGHT, "mrev/s", -5500, 5500, kPiToSensor | kSensorToMotor)           \
  X(0x02, MEASURED_LEFT, "mrev/s", -30000, 30000, kMotorToSensor | kSensorToPi)          \
  X(0x03, MEASURED_RIGHT, "mrev/s", -30000, 30000, kMotorToSensor | kSensorToPi)         \
  X(0x04, DUTY_LEFT, "permille", -1000, 1000, kMotorToSensor | kSensorToPi)              \
  X(0x05, DUTY_RIGHT, "permille", -1000, 1000, kMotorToSensor | kSensorToPi)             \
  X(0x08, HEARTBEAT_PI, "count", 0, 2147483647, kPiToSensor)                             \
  X(0x09, HEARTBEAT_SENSOR, "ms", 0, 2147483647, kSensorToPi)                            \
  X(0x0A, HEARTBEAT_MOTOR, "ms", 0, 2147483647, kMotorToSensor | kSensorToPi)            \
  X(0x0B, ECHO_REQUEST, "token", -2147483647 - 1, 2147483647, kPiToSensor)               \
  X(0x0C, ECHO_REPLY, "token", -2147483647 - 1, 2147483647, kSensorToPi)                 \
  X(0x0D, FIRMWARE_VERSION, "packed", 0, 2147483647, kSensorToPi | kMotorToSensor)       \
  X(0x0E, SENSOR_STOP_REASON, "enum", 0, 7, kSensorToPi)                                 \
  X(0x0F, MOTOR_STOP_REASON, "enum", 0, 7, kMotorToSensor | kSensorToPi)                 \
  X(0x10, SONAR_1, "mm", -1, 5000, kSensorToPi)                                          \
  X(0x11, SONAR_2, "mm", -1, 5000, kSensorToPi)                                          \
  X(0x12, SONAR_3, "mm", -1, 5000, kSensorToPi)                                          \
  X(0x13, SONAR_4, "mm", -1, 5000, kSensorToPi)                                          \
  X(0x14, SONAR_5, "mm", -1, 5000, kSensorToPi)                                          \
  X(0x15, SONAR_6, "mm", -1, 5000, kSensorToPi)                                          \
  X(0x16, SONAR_7, "mm", -1, 5000, kSensorToPi)                                          \
  X(0x17, SONAR_8, "mm", -1, 5000, kSensorToPi)                                          \
  X(0x18, SONAR_9, "mm", -1, 5000, kSensorToPi)                                          \
  X(0x19, SONAR_10, "mm", -1, 5000, kSensorToPi)                                         \
  X(0x1A, SONAR_11, "mm", -1, 5000, kSensorToPi)                                         \
  X(0x20, BUMPER, "bool", 0, 1, kSensorToPi)                                             \
  X(0x21, BUTTONS, "bits", 0, 3, kSensorToPi)                                            \
  X(0x22, RF_MODE, "enum", 0, 2, kSensorToPi)                                            \
  X(0x23, RF_TRIGGER, "bool", 0, 1, kSensorToPi)                                         \
  X(0x24, RF_CH1, "us", 0, 3000, kSensorToPi)                                            \
  X(0x25, RF_CH2, "us", 0, 3000, kSensorToPi)                                            \
  X(0x26, RF_CH3, "us", 0, 3000, kSensorToPi)                                            \
  X(0x27, MOTOR_LINK, "bool", 0, 1, kSensorToPi)                                         \
  X(0x30, PI_RX_FRAMES, "count", 0, 2147483647, kSensorToPi)                             \
  X(0x31, PI_RX_CRC_ERRORS, "count", 0, 2147483647, kSensorToPi)                         \
  X(0x32, PI_RX_FRAMING_ERRORS, "count", 0, 2147483647, kSensorToPi)                     \
  X(0x33, PI_RX_UNKNOWN_IDS, "count", 0, 2147483647, kSensorToPi)                        \
  X(0x34, PI_RX_OUT_OF_RANGE, "count", 0, 2147483647, kSensorToPi)                       \
  X(0x35, PI_RX_SEQ_GAPS, "count", 0, 2147483647, kSensorToPi)                           \
  X(0x36, PI_TX_DROPPED, "count", 0, 2147483647, kSensorToPi)                            \
  X(0x38, MOTOR_LINK_RX_FRAMES, "count", 0, 2147483647, kSensorToPi)                     \
  X(0x39, MOTOR_LINK_RX_CRC_ERRORS, "count", 0, 2147483647, kSensorToPi)                 \
  X(0x3A, MOTOR_LINK_RX_FRAMING_ERRORS, "count", 0, 2147483647, kSensorToPi)             \
  X(0x3B, MOTOR_LINK_RX_UNKNOWN_IDS, "count", 0, 2147483647, kSensorToPi)                \
  X(0x3C, MOTOR_LINK_RX_OUT_OF_RANGE, "count", 0, 2147483647, kSensorToPi)               \
  X(0x3D, MOTOR_LINK_RX_SEQ_GAPS, "count", 0, 2147483647, kSensorToPi)                   \
  X(0x3E, MOTOR_LINK_TX_DROPPED, "count", 0, 2147483647, kSensorToPi)                    \
  X(0x40, MOTOR_RX_FRAMES, "count", 0, 2147483647, kMotorToSensor | kSensorToPi)         \
  X(0x41, MOTOR_RX_CRC_ERRORS, "count", 0, 2147483647, kMotorToSensor | kSensorToPi)     \
  X(0x42, MOTOR_RX_FRAMING_ERRORS, "count", 0, 2147483647, kMotorToSensor | kSensorToPi) \
  X(0x43, MOTOR_RX_UNKNOWN_IDS, "count", 0, 2147483647, kMotorToSensor | kSensorToPi)    \
  X(0x44, MOTOR_RX_OUT_OF_RANGE, "count", 0, 2147483647, kMotorToSensor | kSensorToPi)   \
  X(0x45, MOTOR_RX_SEQ_GAPS, "count", 0, 2147483647, kMotorToSensor | kSensorToPi)       \
  X(0x46, MOTOR_TX_DROPPED, "count", 0, 2147483647, kMotorToSensor | kSensorToPi)

enum DatumId : uint8_t {
#define RM_DATUM_ENUM(id, name, unit, lo, hi, links) name = id,
  RM_DATUMS(RM_DATUM_ENUM)
#undef RM_DATUM_ENUM
};

// Why a board is not obeying the Pi's wheel setpoints (SENSOR_STOP_REASON,
// MOTOR_STOP_REASON).
enum StopReason : uint8_t {
  kDriving = 0,            // setpoints obeyed
  kNoCommandYet = 1,       // since boot: nothing valid received
  kHeartbeatLost = 2,      // the Pi's heartbeat is older than the timeout
  kSetpointTimeout = 3,    // no fresh wheel setpoints
  kTriggerReleased = 4,    // autonomous mode, dead-man trigger not held
  kRfSignalLost = 5,       // no valid pulses from the RC receiver
  kManualMode = 6,         // RC drives; the Pi's setpoints are ignored
  kMotorLinkLost = 7,      // reserved for the Pi's view of the motor board
};

// RF_MODE values
enum RfModeValue : uint8_t { kRfManual = 0, kRfAutonomous = 1, kRfNoSignal = 2 };

// BUTTONS bits
constexpr uint8_t kButtonGreen = 1 << 0;
constexpr uint8_t kButtonBlack = 1 << 1;

// FIRMWARE_VERSION packing: board << 24 | protocol << 16 | major << 8 | minor
enum BoardKind : uint8_t { kSensorBoard = 1, kMotorBoard = 2 };
constexpr int32_t firmware_version(uint8_t board, uint8_t major, uint8_t minor) {
  return (int32_t(board) << 24) | (int32_t(kProtocolVersion) << 16) | (int32_t(major) << 8) | minor;
}

struct DatumInfo {
  int32_t minimum;
  int32_t maximum;
  uint8_t links;
};

// Range and links of a known identifier; false for an unknown one.
inline bool datum_info(uint8_t id, DatumInfo* info) {
  switch (id) {
#define RM_DATUM_CASE(id_, name, unit, lo, hi, links_) \
  case id_:                                            \
    info->minimum = (lo);                              \
    info->maximum = (hi);                              \
    info->links = (links_);                            \
    return true;
    RM_DATUMS(RM_DATUM_CASE)
#undef RM_DATUM_CASE
    default:
      return false;
  }
}

struct Datum {
  uint8_t id;
  int64_t value;
};

// CRC-16/CCITT-FALSE, bitwise (no 512-byte table in the AVR's 8 KB of RAM).
inline uint16_t crc16_update(uint16_t crc, uint8_t byte) {
  crc ^= uint16_t(byte) << 8;
  for (uint8_t bit = 0; bit < 8; ++bit) {
    crc = (crc & 0x8000) ? uint16_t((crc << 1) ^ 0x1021) : uint16_t(crc << 1);
  }
  return crc;
}

inline uint16_t crc16(const uint8_t* data, size_t length) {
  uint16_t crc = 0xFFFF;
  for (size_t i = 0; i < length; ++i) crc = crc16_update(crc, data[i]);
  return crc;
}

// COBS-encode `length` bytes into `out` (at least length + length / 254 + 1
// bytes); returns the encoded length, without the 0x00 delimiter. The
// encoding is the minimal one (no trailing code after a full 254-byte block).
inline size_t cobs_encode(const uint8_t* in, size_t length, uint8_t* out) {
  size_t code_at = 0;
  size_t write = 1;
  uint8_t code = 1;
  for (size_t i = 0; i < length; ++i) {
    const uint8_t byte = in[i];
    if (byte != 0) {
      out[write++] = byte;
      ++code;
    }
    if (byte == 0 || code == 0xFF) {
      out[code_at] = code;
      code = 1;
      code_at = write;
      if (byte == 0 || i + 1 < length) ++write;
    }
  }
  if (code_at < write) out[code_at] = code;
  return write;
}

// COBS-decode `length` bytes (no delimiter) into `out`, which may be `in`
// itself: the decoded data is never longer than the encoded. Returns the
// decoded length, or -1 when the data is not valid COBS.
inline int cobs_decode(const uint8_t* in, size_t length, uint8_t* out) {
  size_t read = 0;
  size_t write = 0;
  while (read < length) {
    const uint8_t code = in[read];
    if (code == 0 || read + code > length) return -1;
    ++read;
    for (uint8_t k = 1; k < code; ++k) out[write++] = in[read++];
    if (code != 0xFF && read < length) out[write++] = 0;
  }
  return int(write);
}

inline void put_le64(uint8_t* out, int64_t value) {
  uint64_t v = uint64_t(value);
  for (uint8_t k = 0; k < 8; ++k) {
    out[k] = uint8_t(v & 0xFF);
    v >>= 8;
  }
}

inline int64_t get_le64(const uint8_t* in) {
  uint64_t v = 0;
  for (int8_t k = 7; k >= 0; --k) v = (v << 8) | in[k];
  return int64_t(v);
}

// Builds frames: add() datums, then finish() writes the COBS frame with its
// delimiter and starts the next one with the next sequence number.
class FrameWriter {
 public:
  // False (and the datum is not added) when the frame is full.
  bool add(uint8_t id, int64_t value) {
    if (count_ >= kMaxDatums) return false;
    uint8_t* at = payload_ + 1 + count_ * kDatumSize;
    at[0] = id;
    put_le64(at + 1, value);
    ++count_;
    return true;
  }

  uint8_t count() const { return count_; }
  uint8_t next_seq() const { return seq_; }

  // Writes the frame into `out` (kMaxFrame bytes) and returns its length,
  // 0 when the frame is empty (nothing is written, no sequence number used).
  size_t finish(uint8_t* out) {
    if (count_ == 0) return 0;
    payload_[0] = seq_;
    size_t n = 1 + count_ * kDatumSize;
    const uint16_t crc = crc16(payload_, n);
    payload_[n++] = uint8_t(crc >> 8);
    payload_[n++] = uint8_t(crc & 0xFF);
    size_t length = cobs_encode(payload_, n, out);
    out[length++] = 0;
    ++seq_;
    count_ = 0;
    return length;
  }

  // Encoded length of the frame as it stands (with its delimiter), so a
  // sender can check the room in its transmit buffer before finishing.
  size_t pending_length() const {
    const size_t n = 1 + count_ * kDatumSize + 2;
    return n + n / 254 + 2;
  }

 private:
  uint8_t payload_[kMaxPayload] = {};
  uint8_t count_ = 0;
  uint8_t seq_ = 0;
};

struct DecoderCounters {
  uint32_t frames = 0;           // valid frames
  uint32_t crc_errors = 0;       // well-formed but the CRC does not match
  uint32_t framing_errors = 0;   // not valid COBS, or a length that is not seq + N datums + crc
  uint32_t oversize = 0;         // longer than the longest frame: dropped at the next 0x00
  uint32_t discarded_bytes = 0;  // bytes of dropped frames
  uint32_t seq_gaps = 0;         // frames missing according to the sequence numbers

  // Damaged stretches dropped, after each of which the decoder realigned on
  // the next 0x00.
  uint32_t resyncs() const { return crc_errors + framing_errors + oversize; }
};

// Streaming decoder: push() bytes as they arrive; when it returns true a
// valid frame is available through seq(), count() and datum() until the next
// push(). Bytes before the first 0x00 after start-up are a partial frame and
// count as one dropped frame, as they would after any line noise.
class FrameDecoder {
 public:
  bool push(uint8_t byte) {
    if (byte != 0) {
      if (length_ < kMaxEncoded) {
        buffer_[length_++] = byte;
      } else {
        overflow_ = true;
        ++overflow_bytes_;
      }
      return false;
    }
    return end_of_frame();
  }

  uint8_t seq() const { return seq_; }
  uint8_t count() const { return count_; }
  Datum datum(uint8_t index) const {
    const uint8_t* at = buffer_ + 1 + index * kDatumSize;
    return Datum{at[0], get_le64(at + 1)};
  }

  DecoderCounters counters;

 private:
  bool end_of_frame() {
    const size_t length = length_;
    length_ = 0;
    if (overflow_) {
      overflow_ = false;
      ++counters.oversize;
      counters.discarded_bytes += uint32_t(length + overflow_bytes_);
      overflow_bytes_ = 0;
      return false;
    }
    if (length == 0) return false;  // 0x00 0x00: an empty frame, used to flush the line
    const int decoded = cobs_decode(buffer_, length, buffer_);
    if (decoded < int(1 + kDatumSize + 2) || (decoded - 3) % kDatumSize != 0) {
      ++counters.framing_errors;
      counters.discarded_bytes += uint32_t(length);
      return false;
    }
    const size_t body = size_t(decoded) - 2;
    const uint16_t expected = uint16_t((uint16_t(buffer_[body]) << 8) | buffer_[body + 1]);
    if (crc16(buffer_, body) != expected) {
      ++counters.crc_errors;
      counters.discarded_bytes += uint32_t(length);
      return false;
    }
    seq_ = buffer_[0];
    count_ = uint8_t((body - 1) / kDatumSize);
    if (seen_any_) counters.seq_gaps += uint8_t(seq_ - expected_seq_);
    seen_any_ = true;
    expected_seq_ = uint8_t(seq_ + 1);
    ++counters.frames;
    return true;
  }

  uint8_t buffer_[kMaxEncoded] = {};
  size_t length_ = 0;
  bool overflow_ = false;
  uint32_t overflow_bytes_ = 0;
  uint8_t seq_ = 0;
  uint8_t count_ = 0;
  bool seen_any_ = false;
  uint8_t expected_seq_ = 0;
};

}  // namespace rm

#endif  // ROBOMAGELLAN_PROTOCOL_H
