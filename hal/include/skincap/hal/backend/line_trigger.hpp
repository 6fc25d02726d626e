// SPDX-License-Identifier: Apache-2.0
// For trigger backends on GPIO lines: the trigger that drives an OutputLine and/or timestamps an
// InputLine, on real lines (hal/gpiod's GpiodTrigger opens them) or on sim lines (hal/sim's
// RecordingLine, ScriptedInputLine) alike, so the sim exercises the driver the box runs. As master
// it drives a pulse train at the frame rate whose active width gives the exposure; as slave it
// timestamps the edges of an external trigger input. Either way wait_edge() returns the start of
// each exposure pulse.
//   master         output set; edges are the active edges it drove (or, with an input too, the
//                  input wired back from the output: the kernel's timestamps)
//   slave          input only; start_pulses() answers not_supported
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "skincap/hal/backend/edge_ring.hpp"
#include "skincap/hal/backend/pulse_scheduler.hpp"
#include "skincap/hal/line.hpp"
#include "skincap/hal/trigger.hpp"

namespace skincap::hal {

struct LineTriggerConfig {
    std::string id = "line-trigger";
    // IMX296 XTR exposes while low: the line idles high and pulses low.
    bool active_low = true;
    // The sensor exposes this much longer than the active pulse (IMX296: 14.26 us), so the
    // active width is PulseTrain::pulse_width_us minus this.
    int64_t exposure_offset_ns = 14'260;
    int rt_priority = 80;                 // SCHED_FIFO priority of the pulse thread; 0: none
    int64_t late_threshold_ns = 200'000;  // an edge this late is counted (PulseStats::late_edges)
    size_t edge_queue = 256;              // edges not yet taken; more are lost and counted
};

class LineTrigger : public Trigger {
  public:
    // The trigger on the lines given (either may be null, not both).
    static Result<std::unique_ptr<LineTrigger>> create(const LineTriggerConfig& config,
                                                       std::unique_ptr<OutputLine> output,
                                                       std::unique_ptr<InputLine> input);
    ~LineTrigger() override;
    LineTrigger(const LineTrigger&) = delete;
    LineTrigger& operator=(const LineTrigger&) = delete;

    const std::string& id() const override { return config_.id; }
    // Slot 0 one period from now. Restarting resets the edge sequence.
    Status start_pulses(const PulseTrain& train) override;
    Status start_pulses_at(const PulseTrain& train, int64_t first_slot_ns);
    Status stop_pulses() override;
    Result<TriggerEdge> wait_edge(int64_t timeout_ns) override;
    TriggerCounters counters() const override;

    // The pulse thread's timing health (master).
    PulseStats pulse_stats() const;
    const PulseScheduler* scheduler() const { return scheduler_.get(); }

  protected:
    // invalid_argument for no line or a bad configuration.
    static Status check(const LineTriggerConfig& config, const OutputLine* output,
                        const InputLine* input);
    LineTrigger(const LineTriggerConfig& config, std::unique_ptr<OutputLine> output,
                std::unique_ptr<InputLine> input);

  private:
    void push_edge(int64_t t_ns);
    void monitor();  // input line thread

    LineTriggerConfig config_;
    std::unique_ptr<OutputLine> output_;
    std::unique_ptr<InputLine> input_;
    std::unique_ptr<PulseScheduler> scheduler_;

    mutable std::mutex mu_;  // edges and counters
    std::condition_variable edge_cv_;
    EdgeRing edges_;  // capacity config_.edge_queue
    uint64_t edge_seq_ = 0;
    bool reporting_ = false;  // wait_edge answers (input monitored, or pulses running)
    TriggerCounters counters_;

    std::atomic<bool> monitoring_{false};
    std::thread monitor_;
};

}  // namespace skincap::hal
