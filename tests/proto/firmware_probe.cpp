// Compiled for the Cortex-M4F by the proto_firmware_compile test: uses the whole device-side API, including
// the header templates, so that a heap allocation, exception or RTTI use anywhere in the codec fails the build
// or shows up as an undefined symbol.
#include "rams/proto/frame_codec.hpp"

namespace {
rams::proto::FrameDecoder decoder;
uint8_t transmit[rams::proto::kMaxFrameSize];
}  // namespace

extern "C" size_t ramsProtoProbe(const uint8_t* received, size_t size) {
  using namespace rams::proto;
  size_t sent = 0;
  decoder.feed(received, size, [&](const DecodedFrame& frame) {
    FrameHeader reply;
    reply.sequence = static_cast<uint16_t>(frame.header.sequence + 1);
    if (Ping ping; decodePayload(frame, ping)) {
      sent += encodeFrame(reply, Pong{ping.nonce}, transmit, sizeof transmit);
    } else if (SetAxis axis; decodePayload(frame, axis)) {
      sent += encodeFrame(reply, Ack{frame.header.sequence, frame.header.type, ResultCode::ok}, transmit,
                          sizeof transmit);
    } else {
      Measurement m{};
      m.count = 1;
      sent += encodeFrame(reply, m, transmit, sizeof transmit);
    }
  });
  return sent + static_cast<size_t>(decoder.stats().crc_errors);
}
