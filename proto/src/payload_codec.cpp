// Payload layouts. Each message's layout is written once, in layout(), and drives both the writer and the
// reader, so encoder and decoder cannot disagree.
#include <cmath>
#include <cstring>
#include <type_traits>

#include "rams/proto/frame_codec.hpp"

#include "frame_assembly.hpp"

namespace rams::proto {
namespace {

bool isFinite(float value) { return std::isfinite(value); }

bool isValidText(const TextField& text) {
  size_t i = 0;
  while (i < text.size() && text[i] >= 0x20 && text[i] <= 0x7E) ++i;
  while (i < text.size() && text[i] == '\0') ++i;
  return i == text.size();
}

uint32_t floatBits(float value) {
  uint32_t bits;
  std::memcpy(&bits, &value, sizeof bits);
  return bits;
}

float bitsFloat(uint32_t bits) {
  float value;
  std::memcpy(&value, &bits, sizeof value);
  return value;
}

class Writer {
 public:
  static constexpr bool kReading = false;
  Writer(uint8_t* out, size_t capacity) : out_(out), capacity_(capacity) {}

  void u8(const uint8_t& value) { put(value, 1); }
  void u16(const uint16_t& value) { put(value, 2); }
  void u32(const uint32_t& value) { put(value, 4); }
  void f32(const float& value) {
    if (!isFinite(value)) ok_ = false;
    put(floatBits(value), 4);
  }
  void f32x3(const std::array<float, 3>& values) {
    for (const float& value : values) f32(value);
  }
  void text(const TextField& value) {
    if (!isValidText(value)) ok_ = false;
    for (char c : value) put(static_cast<uint8_t>(c), 1);
  }
  template <class Enum>
  void enum8(const Enum& value) {
    put(static_cast<uint8_t>(value), 1);
  }
  // An array element of a fixed v1 size; readers skip whatever a newer sender appended to each element.
  template <class Element>
  void element(const Element&, size_t) {}
  void elementSize(size_t v1_size) { put(v1_size, 1); }
  size_t elementStride() const { return 0; }
  // The writer always writes the appended fields.
  bool endsHere() const { return false; }
  void fail() { ok_ = false; }
  bool ok() const { return ok_; }
  size_t size() const { return size_; }

 private:
  void put(uint64_t value, size_t bytes) {
    if (size_ + bytes > capacity_) {
      ok_ = false;
      return;
    }
    for (size_t i = 0; i < bytes; ++i) out_[size_++] = static_cast<uint8_t>(value >> (8 * i));
  }
  uint8_t* out_;
  size_t capacity_;
  size_t size_ = 0;
  bool ok_ = true;
};

class Reader {
 public:
  static constexpr bool kReading = true;
  Reader(const uint8_t* data, size_t size) : data_(data), size_(size) {}

  void u8(uint8_t& value) { value = static_cast<uint8_t>(get(1)); }
  void u16(uint16_t& value) { value = static_cast<uint16_t>(get(2)); }
  void u32(uint32_t& value) { value = static_cast<uint32_t>(get(4)); }
  void f32(float& value) {
    value = bitsFloat(static_cast<uint32_t>(get(4)));
    if (!isFinite(value)) ok_ = false;
  }
  void f32x3(std::array<float, 3>& values) {
    for (float& value : values) f32(value);
  }
  void text(TextField& value) {
    for (char& c : value) c = static_cast<char>(get(1));
    if (!isValidText(value)) ok_ = false;
  }
  template <class Enum>
  void enum8(Enum& value) {
    value = static_cast<Enum>(get(1));
  }
  void elementSize(size_t v1_size) {
    stride_ = get(1);
    if (stride_ < v1_size) ok_ = false;
  }
  size_t elementStride() const { return stride_; }
  // Moves to the next element start: skips the fields a newer sender appended to the previous one.
  void skipTo(size_t position) {
    if (position > size_) {
      ok_ = false;
      return;
    }
    position_ = position;
  }
  size_t position() const { return position_; }
  // True where an older sender's payload may end: the fields after it keep their defaults.
  bool endsHere() const { return ok_ && position_ == size_; }
  void fail() { ok_ = false; }
  bool ok() const { return ok_; }

 private:
  uint64_t get(size_t bytes) {
    if (!ok_ || position_ + bytes > size_) {
      ok_ = false;
      return 0;
    }
    uint64_t value = 0;
    for (size_t i = 0; i < bytes; ++i) value |= static_cast<uint64_t>(data_[position_++]) << (8 * i);
    return value;
  }
  const uint8_t* data_;
  size_t size_;
  size_t position_ = 0;
  size_t stride_ = 0;
  bool ok_ = true;
};

// Message is const for the writer, mutable for the reader.
template <class Io, class T>
using Field = std::conditional_t<Io::kReading, T, const T>;

template <class Io> void sampleLayout(Io& io, Field<Io, MeasurementSample>& s) {
  io.u32(s.time_offset_us);
  io.f32(s.angle_rad);
  io.f32(s.sigma_rad);
  io.f32(s.bias_radps);
  io.u16(s.status);
  io.u8(s.flags);
}
inline constexpr size_t kMeasurementSampleSize = 19;

template <class Io> void sampleLayout(Io& io, Field<Io, RawImuSample>& s) {
  io.u32(s.time_offset_us);
  io.f32x3(s.accel);
  io.f32x3(s.gyro);
}
inline constexpr size_t kRawImuSampleSize = 28;

// count u8, element size u8, then count elements of that size (>= the v1 size).
template <class Io, class Batch>
void batchLayout(Io& io, Batch& batch, size_t v1_element_size) {
  io.u8(batch.count);
  if (batch.count == 0 || batch.count > batch.samples.size()) {
    io.fail();
    return;
  }
  io.elementSize(v1_element_size);
  for (size_t i = 0; i < batch.count && io.ok(); ++i) {
    if constexpr (Io::kReading) {
      const size_t start = io.position();
      sampleLayout(io, batch.samples[i]);
      io.skipTo(start + io.elementStride());
    } else {
      sampleLayout(io, batch.samples[i]);
    }
  }
}

template <class Io> void layout(Io& io, Field<Io, Hello>& m) {
  io.text(m.serial_number);
  io.text(m.firmware_version);
  io.u8(m.accel_chip_id);
  io.u8(m.gyro_chip_id);
  io.u8(m.flags);
  io.f32(m.sample_rate_hz);
  io.f32(m.output_rate_hz);
  io.f32x3(m.axis);
  io.f32x3(m.centre);
  io.f32x3(m.zero_reference);
  if (io.endsHere()) return;
  io.enum8(m.zero_source);
}
template <class Io> void layout(Io& io, Field<Io, Measurement>& m) { batchLayout(io, m, kMeasurementSampleSize); }
template <class Io> void layout(Io& io, Field<Io, RawImu>& m) { batchLayout(io, m, kRawImuSampleSize); }
template <class Io> void layout(Io& io, Field<Io, CalibrationProgress>& m) {
  io.u8(m.positions_captured);
  io.u8(m.positions_needed);
  io.u8(m.flags);
}
template <class Io> void layout(Io& io, Field<Io, CalibrationResult>& m) {
  io.u8(m.accepted);
  io.enum8(m.reason);
  io.u8(m.positions_used);
  io.u16(m.warnings);
  io.f32x3(m.axis);
  io.f32x3(m.centre);
  io.f32(m.plane_residual_mps2);
  io.f32(m.spread_rad);
  io.f32(m.elevation_rad);
  io.f32(m.gyro_axis_angle_rad);
  io.f32(m.axis_sigma_rad);
  if (m.accepted > 1) io.fail();
  if (io.endsHere()) return;
  io.enum8(m.state);
  io.enum8(m.zero_action);
}
template <class Io> void layout(Io& io, Field<Io, Ack>& m) {
  io.u16(m.command_sequence);
  io.enum8(m.command_type);
  io.enum8(m.result);
  if (m.result != ResultCode::ok) io.fail();
}
template <class Io> void layout(Io& io, Field<Io, Nack>& m) {
  io.u16(m.command_sequence);
  io.enum8(m.command_type);
  io.enum8(m.result);
  if (m.result == ResultCode::ok) io.fail();
}
template <class Io> void layout(Io& io, Field<Io, Fault>& m) {
  io.enum8(m.code);
  io.u8(m.active);
  io.u32(m.count);
  io.u32(m.detail);
  if (m.active > 1) io.fail();
}
template <class Io> void layout(Io& io, Field<Io, Pong>& m) { io.u32(m.nonce); }
template <class Io> void layout(Io& io, Field<Io, StartCalibration>& m) { io.u8(m.positions_needed); }
template <class Io> void layout(Io&, Field<Io, CancelCalibration>&) {}
template <class Io> void layout(Io& io, Field<Io, SetZero>& m) {
  if (io.endsHere()) return;
  io.enum8(m.source);
}
template <class Io> void layout(Io& io, Field<Io, SetAxis>& m) {
  io.f32x3(m.axis);
  io.f32x3(m.centre);
  if (io.endsHere()) return;
  io.u8(m.invert);
  if (m.invert > 1) io.fail();
}
template <class Io> void layout(Io& io, Field<Io, AcceptCalibration>& m) {
  io.u8(m.flags);
  io.enum8(m.source);
}
template <class Io> void layout(Io&, Field<Io, DiscardCalibration>&) {}
template <class Io> void layout(Io& io, Field<Io, SetConfig>& m) {
  io.u8(m.fields);
  io.f32(m.output_rate_hz);
  io.u8(m.raw_streaming);
  io.f32(m.stationary_rate_threshold_radps);
  io.f32(m.stationary_accel_variance_m2ps4);
  io.f32(m.min_position_separation_rad);
  if (m.raw_streaming > 1) io.fail();
  if (io.endsHere()) return;
  io.u8(m.invert);
  if (m.invert > 1) io.fail();
}
template <class Io> void layout(Io&, Field<Io, GetInfo>&) {}
template <class Io> void layout(Io& io, Field<Io, Reboot>& m) {
  io.u32(m.magic);
  if (m.magic != Reboot::kMagic) io.fail();
}
template <class Io> void layout(Io& io, Field<Io, Ping>& m) { io.u32(m.nonce); }

}  // namespace

template <class Message>
size_t encodePayload(const Message& message, uint8_t* out, size_t capacity) {
  Writer writer(out, capacity);
  layout(writer, message);
  return writer.ok() ? writer.size() : kInvalidSize;
}

template <class Message>
bool decodePayload(const uint8_t* data, size_t size, Message& message) {
  Message parsed{};
  Reader reader(data, size);
  layout(reader, parsed);
  if (!reader.ok()) return false;
  message = parsed;
  return true;
}

template <class Message>
size_t encodeFrame(const FrameHeader& header, const Message& message, uint8_t* out, size_t capacity) {
  uint8_t raw[kMaxRawFrameSize];
  const size_t payload_size = encodePayload(message, raw + kHeaderSize, kMaxPayloadSize);
  if (payload_size == kInvalidSize) return 0;
  FrameHeader typed = header;
  typed.type = Message::kType;
  return detail::sealFrame(typed, raw, payload_size, out, capacity);
}

#define RAMS_PROTO_INSTANTIATE(M)                                              \
  template size_t encodePayload<M>(const M&, uint8_t*, size_t);                \
  template bool decodePayload<M>(const uint8_t*, size_t, M&);                  \
  template size_t encodeFrame<M>(const FrameHeader&, const M&, uint8_t*, size_t);
RAMS_PROTO_FOR_EACH_MESSAGE(RAMS_PROTO_INSTANTIATE)
#undef RAMS_PROTO_INSTANTIATE

bool isValidPayload(MessageType type, const uint8_t* data, size_t size) {
  switch (type) {
#define RAMS_PROTO_CASE(M) \
  case M::kType: {         \
    M message;             \
    return decodePayload(data, size, message); \
  }
    RAMS_PROTO_FOR_EACH_MESSAGE(RAMS_PROTO_CASE)
#undef RAMS_PROTO_CASE
  }
  return false;
}

}  // namespace rams::proto
