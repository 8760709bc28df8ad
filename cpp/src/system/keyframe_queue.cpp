#include "semnav/system/keyframe_queue.hpp"

namespace semnav {

void KeyFrameQueue::push(std::shared_ptr<KeyFrame> keyframe) {
    {
        std::lock_guard<std::mutex> lock(mutex_);
        queue_.push_back(std::move(keyframe));
    }
    work_.notify_one();
}

std::shared_ptr<KeyFrame> KeyFrameQueue::pop() {
    std::unique_lock<std::mutex> lock(mutex_);
    work_.wait(lock, [this] { return closed_ || !queue_.empty(); });
    if (queue_.empty()) return nullptr;
    auto kf = std::move(queue_.front());
    queue_.pop_front();
    busy_ = true;
    return kf;
}

void KeyFrameQueue::done() {
    {
        std::lock_guard<std::mutex> lock(mutex_);
        busy_ = false;
    }
    idle_.notify_all();
}

void KeyFrameQueue::wait_idle() {
    std::unique_lock<std::mutex> lock(mutex_);
    idle_.wait(lock, [this] { return queue_.empty() && !busy_; });
}

bool KeyFrameQueue::wait_idle_for(std::chrono::duration<double> timeout) {
    std::unique_lock<std::mutex> lock(mutex_);
    return idle_.wait_for(lock, timeout, [this] { return queue_.empty() && !busy_; });
}

void KeyFrameQueue::close() {
    {
        std::lock_guard<std::mutex> lock(mutex_);
        closed_ = true;
    }
    work_.notify_all();
}

size_t KeyFrameQueue::size() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return queue_.size();
}

bool KeyFrameQueue::idle() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return queue_.empty() && !busy_;
}

}  // namespace semnav
