// SPDX-License-Identifier: Apache-2.0
// Datagram to frame on the workstation (stream_receiver.hpp).
#include "skincap/net/udp/stream_receiver.hpp"

#include <algorithm>
#include <cmath>

namespace skincap::net {

StreamReceiver::StreamReceiver(const StreamReceiverOptions& options,
                               std::function<void(const std::string&)> log)
    : decoder_(options.decoder), offset_(options.offset_window_ns), log_(std::move(log)) {}

void StreamReceiver::push(std::span<const uint8_t> datagram, int64_t receive_ns) {
    ++counters_.datagrams;
    counters_.bytes += datagram.size();
    if (recorder_ != nullptr) {
        // Raw and first: the recording holds what arrived, bad datagrams included.
        if (auto s = recorder_->append(receive_ns, datagram); !s) {
            ++counters_.record_failures;
            if (!logged_record_ && log_)
                log_(s.error().message + " (further failures only counted)");
            logged_record_ = true;
        }
    }
    const DecoderCounters before = decoder_.counters();
    const Status s = decoder_.push(datagram, receive_ns);
    if (s.ok()) {
        // Accepted (our stream, checksum good): its transmit stamp is a clock offset sample.
        if (auto h = parse_header(datagram); h.ok() && h->transmit_ns != 0)
            offset_.add(h->transmit_ns, receive_ns);
        return;
    }
    const DecoderCounters& after = decoder_.counters();
    if (after.foreign_stream > before.foreign_stream && !logged_foreign_) {
        logged_foreign_ = true;
        if (log_)
            log_("rejecting datagrams of another stream (listening to stream " +
                 std::to_string(decoder_.stream_id()) + "): " + s.error().message +
                 " (further ones only counted)");
    }
    if (after.bad_version > before.bad_version && !logged_version_) {
        logged_version_ = true;
        if (log_)
            log_("rejecting datagrams of an incompatible protocol version: " + s.error().message +
                 " (further ones only counted)");
    }
}

std::optional<ReceivedFrame> StreamReceiver::pop_frame() {
    auto f = decoder_.pop_frame();
    if (!f)
        return std::nullopt;
    ReceivedFrame r;
    r.latency_ns = offset_.latency_ns(f->capture_ns, f->receive_ns);
    r.frame = std::move(*f);
    return r;
}

int64_t percentile(std::vector<int64_t>& samples, double p) {
    if (samples.empty())
        return 0;
    std::sort(samples.begin(), samples.end());
    const double rank = std::ceil(std::clamp(p, 0.0, 100.0) / 100.0 * double(samples.size()));
    const size_t i = rank < 1 ? 0 : size_t(rank) - 1;
    return samples[std::min(i, samples.size() - 1)];
}

}  // namespace skincap::net
