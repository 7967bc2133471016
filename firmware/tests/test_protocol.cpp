// The C++ codec against the shared vectors, plus stream-level behaviour.
#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "../common/protocol.h"
#include "check.h"

extern const char* g_vectors_path;

namespace {

std::vector<uint8_t> unhex(const std::string& text) {
  std::vector<uint8_t> out;
  if (text == "-") return out;
  for (size_t i = 0; i + 1 < text.size(); i += 2) out.push_back(uint8_t(std::stoul(text.substr(i, 2), nullptr, 16)));
  return out;
}

struct Vectors {
  std::vector<std::vector<std::string>> lines;
  explicit Vectors(const char* path) {
    std::ifstream in(path);
    std::string line;
    while (std::getline(in, line)) {
      if (line.empty() || line[0] == '#') continue;
      std::istringstream words(line);
      std::vector<std::string> tokens;
      std::string word;
      while (words >> word) tokens.push_back(word);
      lines.push_back(tokens);
    }
  }
};

std::vector<rm::Datum> parse_datums(const std::string& spec) {
  std::vector<rm::Datum> datums;
  std::istringstream items(spec);
  std::string item;
  while (std::getline(items, item, ',')) {
    const size_t eq = item.find('=');
    datums.push_back(rm::Datum{uint8_t(std::stoul(item.substr(0, eq), nullptr, 16)),
                               int64_t(std::stoll(item.substr(eq + 1)))});
  }
  return datums;
}

// Decode a whole byte string, collecting every completed frame's datums.
struct Decoded {
  std::vector<uint8_t> seqs;
  std::vector<std::vector<rm::Datum>> frames;
};

Decoded decode_all(rm::FrameDecoder& decoder, const std::vector<uint8_t>& bytes) {
  Decoded out;
  for (uint8_t b : bytes) {
    if (decoder.push(b)) {
      out.seqs.push_back(decoder.seq());
      std::vector<rm::Datum> datums;
      for (uint8_t i = 0; i < decoder.count(); ++i) datums.push_back(decoder.datum(i));
      out.frames.push_back(datums);
    }
  }
  return out;
}

uint32_t counter(const rm::DecoderCounters& c, const std::string& name) {
  if (name == "crc_errors") return c.crc_errors;
  if (name == "framing_errors") return c.framing_errors;
  if (name == "oversize") return c.oversize;
  return 0xFFFFFFFF;
}

}  // namespace

TEST(vectors_file_is_read) {
  Vectors v(g_vectors_path);
  CHECK(v.lines.size() > 20);
}

TEST(crc_vectors) {
  int seen = 0;
  for (const auto& t : Vectors(g_vectors_path).lines) {
    if (t[0] != "crc") continue;
    ++seen;
    const uint16_t crc = rm::crc16(reinterpret_cast<const uint8_t*>(t[1].data()), t[1].size());
    CHECK_EQ(crc, uint16_t(std::stoul(t[2], nullptr, 16)));
  }
  CHECK(seen >= 2);
}

TEST(cobs_vectors_both_ways) {
  int seen = 0;
  for (const auto& t : Vectors(g_vectors_path).lines) {
    if (t[0] != "cobs") continue;
    ++seen;
    const auto data = unhex(t[1]);
    const auto encoded = unhex(t[2]);
    std::vector<uint8_t> out(data.size() + data.size() / 254 + 2);
    const size_t n = rm::cobs_encode(data.data(), data.size(), out.data());
    out.resize(n);
    CHECK(out == encoded);
    std::vector<uint8_t> back(encoded.size());
    const int m = rm::cobs_decode(encoded.data(), encoded.size(), back.data());
    CHECK_EQ(m, int(data.size()));
    back.resize(m < 0 ? 0 : size_t(m));
    CHECK(back == data);
  }
  CHECK(seen >= 10);
}

TEST(frame_vectors_encode_and_decode) {
  int seen = 0;
  for (const auto& t : Vectors(g_vectors_path).lines) {
    if (t[0] != "frame") continue;
    ++seen;
    const uint8_t seq = uint8_t(std::stoul(t[2]));
    const auto datums = parse_datums(t[3]);
    const auto expected = unhex(t[4]);

    rm::FrameWriter writer;
    for (uint8_t k = 0; k < seq; ++k) {  // walk the writer's sequence number up to seq
      writer.add(0x08, 0);
      uint8_t scratch[rm::kMaxFrame];
      writer.finish(scratch);
    }
    for (const auto& d : datums) CHECK(writer.add(d.id, d.value));
    CHECK(writer.pending_length() >= expected.size());
    uint8_t out[rm::kMaxFrame];
    const size_t n = writer.finish(out);
    CHECK(std::vector<uint8_t>(out, out + n) == expected);

    rm::FrameDecoder decoder;
    decoder.push(0);  // start in step
    const Decoded got = decode_all(decoder, expected);
    CHECK_EQ(got.frames.size(), size_t(1));
    if (got.frames.size() != 1) continue;
    CHECK_EQ(got.seqs[0], seq);
    CHECK_EQ(got.frames[0].size(), datums.size());
    for (size_t i = 0; i < datums.size() && i < got.frames[0].size(); ++i) {
      CHECK_EQ(got.frames[0][i].id, datums[i].id);
      CHECK(got.frames[0][i].value == datums[i].value);
    }
  }
  CHECK(seen >= 5);
}

TEST(reject_vectors_count_the_right_error) {
  int seen = 0;
  for (const auto& t : Vectors(g_vectors_path).lines) {
    if (t[0] != "reject") continue;
    ++seen;
    rm::FrameDecoder decoder;
    decoder.push(0);
    const Decoded got = decode_all(decoder, unhex(t[3]));
    CHECK_EQ(got.frames.size(), size_t(0));
    CHECK_EQ(counter(decoder.counters, t[2]), uint32_t(1));
    CHECK_EQ(decoder.counters.resyncs(), uint32_t(1));
  }
  CHECK(seen >= 5);
}

TEST(decoder_resynchronises_after_garbage) {
  rm::FrameWriter writer;
  std::vector<uint8_t> stream = {0x13, 0x37, 0xAB};  // noise before the first delimiter
  for (int k = 0; k < 3; ++k) {
    writer.add(rm::HEARTBEAT_PI, k);
    uint8_t out[rm::kMaxFrame];
    const size_t n = writer.finish(out);
    stream.insert(stream.end(), out, out + n);
    if (k == 0) stream.insert(stream.end(), {0x55, 0x66, 0x00});  // a damaged stretch between frames
  }
  rm::FrameDecoder decoder;
  const Decoded got = decode_all(decoder, stream);
  CHECK_EQ(got.frames.size(), size_t(2));  // the first merged with the leading noise
  CHECK_EQ(decoder.counters.frames, uint32_t(2));
  CHECK_EQ(decoder.counters.resyncs(), uint32_t(2));
  CHECK_EQ(decoder.counters.seq_gaps, uint32_t(0));  // seq 1 then 2
}

TEST(decoder_counts_sequence_gaps) {
  rm::FrameWriter writer;
  rm::FrameDecoder decoder;
  decoder.push(0);
  uint8_t out[rm::kMaxFrame];
  for (int k = 0; k < 6; ++k) {
    writer.add(rm::HEARTBEAT_PI, k);
    const size_t n = writer.finish(out);
    if (k == 2 || k == 3) continue;  // two frames lost on the line
    for (size_t i = 0; i < n; ++i) decoder.push(out[i]);
  }
  CHECK_EQ(decoder.counters.frames, uint32_t(4));
  CHECK_EQ(decoder.counters.seq_gaps, uint32_t(2));
}

TEST(oversize_stretch_is_dropped_and_the_next_frame_kept) {
  rm::FrameDecoder decoder;
  decoder.push(0);
  for (int k = 0; k < 1000; ++k) decoder.push(0x77);
  rm::FrameWriter writer;
  writer.add(rm::HEARTBEAT_PI, 9);
  uint8_t out[rm::kMaxFrame];
  const size_t n = writer.finish(out);
  int frames = 0;
  decoder.push(0);
  for (size_t i = 0; i < n; ++i) frames += decoder.push(out[i]) ? 1 : 0;
  CHECK_EQ(frames, 1);
  CHECK_EQ(decoder.counters.oversize, uint32_t(1));
  CHECK_EQ(decoder.counters.discarded_bytes, uint32_t(1000));
}

TEST(writer_refuses_a_seventeenth_datum) {
  rm::FrameWriter writer;
  for (size_t k = 0; k < rm::kMaxDatums; ++k) CHECK(writer.add(rm::SONAR_1, int64_t(k)));
  CHECK(!writer.add(rm::SONAR_1, 99));
  const size_t announced = writer.pending_length();
  uint8_t out[rm::kMaxFrame];
  const size_t n = writer.finish(out);
  CHECK_EQ(n, announced);  // exact below 254 payload bytes
  CHECK_EQ(n, rm::kMaxFrame);
}

TEST(datum_table_knows_ranges_and_links) {
  rm::DatumInfo info{};
  CHECK(rm::datum_info(rm::SETPOINT_LEFT, &info));
  CHECK_EQ(info.maximum, int32_t(5500));
  CHECK(info.links & rm::kPiToSensor);
  CHECK(!(info.links & rm::kSensorToPi));
  CHECK(!rm::datum_info(0x06, &info));
  CHECK(!rm::datum_info(0xFF, &info));
  CHECK_EQ(rm::firmware_version(rm::kMotorBoard, 1, 2), int32_t(0x02010102));
}

// Random bytes must never make the decoder touch memory it does not own
// (make check-sanitized runs this under AddressSanitizer) nor produce a
// frame from noise.
TEST(decoder_survives_random_noise) {
  uint32_t state = 12345;
  auto next = [&state]() {
    state = state * 1664525u + 1013904223u;
    return uint8_t(state >> 24);
  };
  rm::FrameDecoder decoder;
  int frames = 0;
  for (int k = 0; k < 200000; ++k) {
    // short runs between zeros too, so that COBS and length checks are reached
    const uint8_t b = (k % 97 == 0) ? 0 : next();
    frames += decoder.push(b) ? 1 : 0;
  }
  CHECK_EQ(frames, 0);
  CHECK(decoder.counters.resyncs() > 1000);
}
