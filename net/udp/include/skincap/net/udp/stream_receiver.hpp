// SPDX-License-Identifier: Apache-2.0
// Everything the workstation does with a datagram once it has it, whatever its source (a socket,
// or a stream recording replayed): record it raw, reassemble it (net::Decoder), feed the clock
// offset estimator, and hand out frames with their latency. Pure (no sockets, no clocks): the
// receive times come with the datagrams.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "skincap/net/udp/clock_offset.hpp"
#include "skincap/net/wire/stream_recording.hpp"
#include "skincap/net/wire/wire.hpp"

namespace skincap::net {

struct StreamReceiverOptions {
    DecoderConfig decoder;
    int64_t offset_window_ns = 10'000'000'000;  // ClockOffsetEstimator's window
};

struct ReceivedFrame {
    DecodedFrame frame;
    // receive (last fragment) - capture - offset [ns]; empty before any offset estimate.
    std::optional<int64_t> latency_ns;
};

struct StreamReceiverCounters {
    uint64_t datagrams = 0;
    uint64_t bytes = 0;
    uint64_t record_failures = 0;  // datagrams the recorder failed to write
};

class StreamReceiver {
  public:
    // log: called with one line the first time each kind of rejection happens (another stream,
    // another protocol version, a recording write failure): one line, then counters only.
    explicit StreamReceiver(const StreamReceiverOptions& options = {},
                            std::function<void(const std::string&)> log = {});

    // Every datagram goes to the recorder (if any) first, as it arrived, then to the decoder.
    void set_recorder(StreamRecorder* recorder) { recorder_ = recorder; }

    void push(std::span<const uint8_t> datagram, int64_t receive_ns);
    // The end of the stream: pending frames come out (partial where fragments are missing).
    void flush() { decoder_.flush(); }

    std::optional<ReceivedFrame> pop_frame();

    const DecoderCounters& decoder_counters() const { return decoder_.counters(); }
    const StreamReceiverCounters& counters() const { return counters_; }
    const ClockOffsetEstimator& clock_offset() const { return offset_; }
    const std::optional<Announce>& last_announce() const { return decoder_.last_announce(); }
    uint32_t stream_id() const { return decoder_.stream_id(); }

  private:
    Decoder decoder_;
    ClockOffsetEstimator offset_;
    std::function<void(const std::string&)> log_;
    StreamRecorder* recorder_ = nullptr;
    StreamReceiverCounters counters_;
    bool logged_foreign_ = false, logged_version_ = false, logged_record_ = false;
};

// Percentile p (0..100) of samples by nearest rank; sorts `samples`. 0 for none.
int64_t percentile(std::vector<int64_t>& samples, double p);

}  // namespace skincap::net
