// Binary device frames: header + payload + CRC-32C, COBS stuffed, terminated by 0x00 (proto/README.md §1).
// Encoder and incremental decoder for both ends of the link; no heap, no exceptions, bounded loops.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>

#include "rams/proto/device_messages.hpp"

namespace rams::proto {

// Unstuffed frame: version u8, type u8, sequence u16, device_time_us u64, payload, CRC-32C u32 (all LE).
inline constexpr size_t kHeaderSize = 12;
inline constexpr size_t kCrcSize = 4;
inline constexpr size_t kMaxPayloadSize = 240;
inline constexpr size_t kMaxRawFrameSize = kHeaderSize + kMaxPayloadSize + kCrcSize;  // 256
// Largest COBS output for n input bytes (one code byte per started 254-byte block), without the delimiter.
inline constexpr size_t cobsMaxEncodedSize(size_t n) { return n + n / 254 + 1; }
// Largest frame on the wire, delimiter included: a buffer this big always holds one encoded frame.
inline constexpr size_t kMaxFrameSize = cobsMaxEncodedSize(kMaxRawFrameSize) + 1;  // 259

struct FrameHeader {
  uint8_t version = kProtocolVersion;
  MessageType type = MessageType::ping;  // encodeFrame() writes the message's own type, whatever this says
  uint16_t sequence = 0;                 // per sender, +1 per frame, wraps; acks quote a command's sequence
  uint64_t device_time_us = 0;           // µs since device boot (device clock), time of the first sample
};

// A frame that passed COBS, CRC, version, type and payload checks. payload points into the decoder and is
// valid only during the handler call. payload_size may exceed the known layout (newer sender): ignore the tail.
struct DecodedFrame {
  FrameHeader header;
  const uint8_t* payload = nullptr;
  size_t payload_size = 0;
};

// CRC-32C (Castagnoli, reflected, init and xorout 0xFFFFFFFF; check value of "123456789" is 0xE3069283).
uint32_t crc32c(const uint8_t* data, size_t size);

// COBS-encodes `size` bytes into out (no delimiter). Returns the encoded size, 0 if capacity is too small.
size_t cobsEncode(const uint8_t* data, size_t size, uint8_t* out, size_t capacity);

// Payload of one message (no header, no CRC). Returns the payload size, or kInvalidSize when a field is out of
// range (count, non-finite float, text not printable ASCII, wrong magic) or it does not fit.
inline constexpr size_t kInvalidSize = static_cast<size_t>(-1);
template <class Message>
size_t encodePayload(const Message& message, uint8_t* out, size_t capacity);

// Parses a payload of the message's type. Checks length and ranges; ignores bytes after the known layout.
template <class Message>
bool decodePayload(const uint8_t* data, size_t size, Message& message);
// Same, and false if the frame is of another type.
template <class Message>
bool decodePayload(const DecodedFrame& frame, Message& message) {
  return frame.header.type == Message::kType && decodePayload(frame.payload, frame.payload_size, message);
}
// Whether decodePayload() of the given known type would succeed.
bool isValidPayload(MessageType type, const uint8_t* data, size_t size);

// Complete delimited frame into out: returns its size (<= kMaxFrameSize), or 0 if the message is invalid or
// the frame does not fit in capacity.
template <class Message>
size_t encodeFrame(const FrameHeader& header, const Message& message, uint8_t* out, size_t capacity);

// Frames with an already encoded payload (used by encodeFrame and by relays). Returns 0 as above.
size_t encodeFrameFromPayload(const FrameHeader& header, const uint8_t* payload, size_t payload_size,
                              uint8_t* out, size_t capacity);

// Counters since construction. Once its frame has ended, every wire byte other than a 0x00 delimiter is either
// in a delivered frame or in dropped_bytes, and every discarded frame increments exactly one error counter.
struct DecoderStats {
  uint64_t frames = 0;          // valid frames delivered to the handler
  uint64_t crc_errors = 0;      // CRC-32C mismatch
  uint64_t oversize = 0;        // more than kMaxRawFrameSize bytes after unstuffing
  uint64_t unknown_type = 0;    // message type this version does not know (newer sender); skipped
  uint64_t malformed = 0;       // known type, payload too short or a field out of range
  uint64_t bad_version = 0;     // version byte below kMinProtocolVersion
  uint64_t cobs_errors = 0;     // COBS block cut short by a delimiter (e.g. line noise, truncated frame)
  uint64_t runts = 0;           // shorter than header + CRC
  uint64_t dropped_bytes = 0;   // wire bytes of all discarded frames (delimiters not counted)
};

// Incremental decoder: feed any chunks of the byte stream; calls onFrame(const DecodedFrame&) per valid frame.
// Resynchronises at the next 0x00 after any garbage. Empty frames (two delimiters in a row) are ignored,
// so a sender may start with 0x00 to flush a partial frame in the receiver. The handler must not feed() the
// same decoder (the payload it is given lives in the decoder's buffer).
class FrameDecoder {
 public:
  template <class Handler>
  void feed(const uint8_t* data, size_t size, Handler&& onFrame) {
    size_t i = 0;
    while (i < size) {
      if (block_remaining_ != 0 && !overflow_ && data[i] != 0) {  // consumes >= 1 byte
        i += copyBlockData(data + i, size - i);
        continue;
      }
      const uint8_t byte = data[i++];
      if (byte == 0) {
        DecodedFrame frame;
        if (finishFrame(frame)) onFrame(static_cast<const DecodedFrame&>(frame));
      } else {
        pushStuffed(byte);
      }
    }
  }

  // Forgets a partial frame (e.g. after the link was reopened); its bytes count as dropped.
  void reset();
  const DecoderStats& stats() const { return stats_; }

 private:
  // A code byte, or any byte of a frame already too long.
  void pushStuffed(uint8_t byte) {
    ++wire_bytes_;
    if (overflow_) return;
    if (block_ends_with_zero_) pushRaw(0);  // the zero the previous block stood for
    block_ends_with_zero_ = byte != 0xFF;
    block_remaining_ = static_cast<uint8_t>(byte - 1);
  }
  void pushRaw(uint8_t byte) {
    if (size_ == kMaxRawFrameSize) {
      overflow_ = true;
      return;
    }
    buffer_[size_++] = byte;
  }
  // Copies the data bytes of the current COBS block in one go, stopping before a delimiter (which then ends
  // the frame with the block cut short). Returns the bytes consumed.
  size_t copyBlockData(const uint8_t* data, size_t available) {
    size_t n = block_remaining_ < available ? block_remaining_ : available;
    if (const void* zero = std::memchr(data, 0, n)) n = static_cast<size_t>(static_cast<const uint8_t*>(zero) - data);
    wire_bytes_ += n;
    block_remaining_ = static_cast<uint8_t>(block_remaining_ - n);
    if (n > kMaxRawFrameSize - size_) {
      overflow_ = true;
    } else {
      std::memcpy(buffer_ + size_, data, n);
      size_ += n;
    }
    return n;
  }
  bool finishFrame(DecodedFrame& frame);
  void startFrame();

  uint8_t buffer_[kMaxRawFrameSize];
  size_t size_ = 0;
  size_t wire_bytes_ = 0;
  uint8_t block_remaining_ = 0;
  bool block_ends_with_zero_ = false;
  bool overflow_ = false;
  DecoderStats stats_{};
};

// Every message type, for explicit instantiation and for tests.
#define RAMS_PROTO_FOR_EACH_MESSAGE(X)                                                                   \
  X(Hello) X(Measurement) X(RawImu) X(CalibrationProgress) X(CalibrationResult) X(Ack) X(Nack) X(Fault) \
  X(Pong) X(StartCalibration) X(CancelCalibration) X(SetZero) X(SetAxis) X(SetConfig) X(GetInfo)        \
  X(Reboot) X(Ping) X(AcceptCalibration) X(DiscardCalibration)

#define RAMS_PROTO_DECLARE_EXTERN(M)                                                   \
  extern template size_t encodePayload<M>(const M&, uint8_t*, size_t);                 \
  extern template bool decodePayload<M>(const uint8_t*, size_t, M&);                   \
  extern template size_t encodeFrame<M>(const FrameHeader&, const M&, uint8_t*, size_t);
RAMS_PROTO_FOR_EACH_MESSAGE(RAMS_PROTO_DECLARE_EXTERN)
#undef RAMS_PROTO_DECLARE_EXTERN

}  // namespace rams::proto
