// The one writer thread: jobs from a bounded queue are applied to its Store (storage.hpp) in batched transactions (one BEGIN/COMMIT for
// everything that queued up meanwhile, each job inside its own SAVEPOINT so one bad job cannot undo the others).
// A job's completion runs on the writer thread only after its transaction committed: acks to gateways are sent
// from there, so nothing is acknowledged that is not on disk.
#pragma once
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <future>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include <memory>

namespace rams::server {
class Store;
}

namespace rams::server {

struct WriterStats {
  std::atomic<uint64_t> jobs{0};          // jobs committed
  std::atomic<uint64_t> failed_jobs{0};   // jobs whose apply threw
  std::atomic<uint64_t> transactions{0};  // COMMITs
  std::atomic<uint64_t> commit_ns_total{0};  // time spent in transactions, ns (for the DB latency metric)
  std::atomic<uint64_t> last_commit_ns{0};   // duration of the last transaction, ns
  std::atomic<uint64_t> queue_depth{0};
};

// The writer thread's name (top -H, the benchmarks' CPU reports).
inline constexpr const char* kWriterThreadName = "rams-writer";

class Writer {
 public:
  struct Job {
    std::function<void(Store&)> apply;  // runs inside the transaction; throw to fail this job only
    // Runs after COMMIT (ok) or after the job failed (ok=false with the reason). Must not block.
    std::function<void(bool ok, const std::string& error)> done;
  };

  // Opens its own connection to location (a SQLite path or a PostgreSQL URI, storage.hpp; the schema must already
  // be migrated). capacity bounds the queue in jobs.
  Writer(const std::string& location, size_t capacity);
  ~Writer();
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  // Returns false (and keeps nothing) when the queue is full: the caller applies backpressure.
  bool tryPush(Job job);
  // Waits for queue space up to the timeout; for REST handlers and maintenance, never for ingest.
  bool push(Job job, std::chrono::milliseconds timeout);
  // Runs fn on the writer and returns its result, or throws on timeout / failure.
  template <class T>
  T call(std::function<T(Store&)> fn, std::chrono::milliseconds timeout = std::chrono::seconds(10));

  // Finishes the queued jobs, then stops the thread.
  void stop();
  const WriterStats& stats() const { return stats_; }
  size_t capacity() const { return capacity_; }

 private:
  void run();

  std::unique_ptr<Store> store_;
  size_t capacity_;
  std::mutex mutex_;
  std::condition_variable not_empty_, not_full_;
  std::deque<Job> queue_;
  bool stopping_ = false;
  WriterStats stats_;
  std::thread thread_;
};

class WriterError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

template <class T>
T Writer::call(std::function<T(Store&)> fn, std::chrono::milliseconds timeout) {
  auto promise = std::make_shared<std::promise<T>>();
  auto future = promise->get_future();
  auto result = std::make_shared<std::optional<T>>();
  Job job{[fn = std::move(fn), result](Store& store) { *result = fn(store); },
          [promise, result](bool ok, const std::string& error) {
            if (ok) {
              promise->set_value(std::move(**result));
            } else {
              promise->set_exception(std::make_exception_ptr(WriterError(error)));
            }
          }};
  if (!push(std::move(job), timeout)) throw WriterError("database writer queue is full");
  if (future.wait_for(timeout) != std::future_status::ready) throw WriterError("database writer timed out");
  return future.get();
}

}  // namespace rams::server
