#pragma once
#include <chrono>
#include <condition_variable>
#include <deque>
#include <memory>
#include <mutex>

#include "semnav/map/keyframe.hpp"

namespace semnav {

/// Hand-over of keyframes from tracking to local mapping: a queue with a condition variable
/// (the consumer sleeps until there is work or the queue closes, no polling), plus a wait for
/// "all work done" so a run can finish with a complete map.
class KeyFrameQueue {
public:
    void push(std::shared_ptr<KeyFrame> keyframe);
    /// Blocks until a keyframe is available (marks the consumer busy) or the queue is closed
    /// and empty (returns null).
    std::shared_ptr<KeyFrame> pop();
    /// The consumer finished the keyframe it popped last.
    void done();
    /// Blocks until the queue is empty and the consumer idle.
    void wait_idle();
    /// The same, for at most `timeout`; whether it became idle.
    bool wait_idle_for(std::chrono::duration<double> timeout);
    void close();

    size_t size() const;
    bool idle() const;

private:
    mutable std::mutex mutex_;
    std::condition_variable work_, idle_;
    std::deque<std::shared_ptr<KeyFrame>> queue_;
    bool busy_ = false, closed_ = false;
};

}  // namespace semnav
