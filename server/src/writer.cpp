#include "rams/server/writer.hpp"

#include <pthread.h>

#include <chrono>
#include <vector>

#include "storage.hpp"

namespace rams::server {

namespace {
// Upper bound of jobs per transaction: keeps a commit short enough that acks and REST writes stay prompt.
constexpr size_t kMaxJobsPerTransaction = 512;
// Store::idle() runs this long after the last time when writes have paused: SQLite checkpoints its WAL then, so a
// quiet server does not keep up to wal_autocheckpoint pages in it (a passive checkpoint: it never waits for readers).
constexpr auto kCheckpointInterval = std::chrono::seconds(1);
}  // namespace

Writer::Writer(const std::string& location, size_t capacity)
    : store_(openStore(location, Store::Mode::writer)), capacity_(capacity == 0 ? 1 : capacity) {
  thread_ = std::thread([this] { run(); });
  // Named, so that top -H and the benchmarks' CPU reports tell the one writer from the network threads.
  ::pthread_setname_np(thread_.native_handle(), kWriterThreadName);
}

Writer::~Writer() { stop(); }

bool Writer::tryPush(Job job) {
  {
    std::lock_guard lock(mutex_);
    if (stopping_ || queue_.size() >= capacity_) return false;
    queue_.push_back(std::move(job));
    stats_.queue_depth = queue_.size();
  }
  not_empty_.notify_one();
  return true;
}

bool Writer::push(Job job, std::chrono::milliseconds timeout) {
  {
    std::unique_lock lock(mutex_);
    if (!not_full_.wait_for(lock, timeout, [&] { return stopping_ || queue_.size() < capacity_; })) return false;
    if (stopping_) return false;
    queue_.push_back(std::move(job));
    stats_.queue_depth = queue_.size();
  }
  not_empty_.notify_one();
  return true;
}

void Writer::stop() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  not_empty_.notify_all();
  not_full_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void Writer::run() {
  std::vector<Job> jobs;
  std::vector<std::string> errors;
  bool written = false;  // since the last checkpoint
  auto last_checkpoint = std::chrono::steady_clock::now();
  for (;;) {
    jobs.clear();
    {
      std::unique_lock lock(mutex_);
      const auto ready = [&] { return stopping_ || !queue_.empty(); };
      if (written) {
        if (!not_empty_.wait_until(lock, last_checkpoint + kCheckpointInterval, ready)) {
          lock.unlock();
          try {
            store_->idle();
          } catch (const std::exception&) {
            // A full disk fails the checkpoint too; autocheckpoint and the next interval try again.
          }
          written = false;
          last_checkpoint = std::chrono::steady_clock::now();
          continue;
        }
      } else {
        not_empty_.wait(lock, ready);
      }
      if (queue_.empty() && stopping_) return;
      while (!queue_.empty() && jobs.size() < kMaxJobsPerTransaction) {
        jobs.push_back(std::move(queue_.front()));
        queue_.pop_front();
      }
      stats_.queue_depth = queue_.size();
    }
    not_full_.notify_all();

    const auto started = std::chrono::steady_clock::now();
    errors.assign(jobs.size(), std::string());
    bool committed = false;
    std::string commit_error;
    try {
      store_->begin();
      try {
        for (size_t i = 0; i < jobs.size(); ++i) {
          store_->savepoint();
          try {
            jobs[i].apply(*store_);
            store_->releaseSavepoint();
          } catch (const std::exception& error) {
            errors[i] = error.what();
            if (errors[i].empty()) errors[i] = "unknown error";
            store_->rollbackSavepoint();
          }
        }
        store_->commit();
        committed = true;
      } catch (...) {
        try {
          store_->rollback();
        } catch (const std::exception&) {
          // The connection is gone: the next begin() fails too and says why.
        }
        throw;
      }
    } catch (const std::exception& error) {
      commit_error = std::string("transaction failed: ") + error.what();
    }
    const auto elapsed =
        std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - started).count();
    stats_.last_commit_ns = static_cast<uint64_t>(elapsed);
    stats_.commit_ns_total += static_cast<uint64_t>(elapsed);
    if (committed) ++stats_.transactions;
    if (!written) last_checkpoint = std::chrono::steady_clock::now();
    written = true;
    for (size_t i = 0; i < jobs.size(); ++i) {
      const bool ok = committed && errors[i].empty();
      if (ok) {
        ++stats_.jobs;
      } else {
        ++stats_.failed_jobs;
      }
      if (jobs[i].done) jobs[i].done(ok, committed ? errors[i] : commit_error);
    }
  }
}

}  // namespace rams::server
