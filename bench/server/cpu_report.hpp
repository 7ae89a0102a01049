// Where the CPU went during a benchmark run, from /proc: this process's threads grouped by name, other processes in
// named groups (a PostgreSQL cluster, NATS nodes), and the whole machine. Per group: cores used (CPU seconds over
// the run's seconds) and cores' worth of time its threads were runnable but waited for a CPU (schedstat's run-queue
// wait): a thread that waits much is starved by the machine's load, one that neither runs nor waits is blocked.
#pragma once
#include <map>
#include <string>
#include <vector>

namespace rams::bench {

struct Usage {
  double cpu_s = 0;     // on a CPU
  double waited_s = 0;  // runnable, waiting for a CPU
};

// Processes outside this one whose CPU the report shows, by group name.
using ProcessGroups = std::map<std::string, std::vector<long>>;

struct CpuSnapshot {
  std::map<std::string, std::pair<std::string, Usage>> threads;  // tid -> (name, usage)
  std::map<std::string, std::map<long, Usage>> processes;        // group -> pid -> usage
  double machine_busy_s = 0;                                     // every core, less idle and iowait
};

CpuSnapshot cpuSnapshot(const ProcessGroups& processes);

// The postmaster of the PostgreSQL cluster behind uri and its children (backends, WAL writer, checkpointer...).
std::vector<long> postgresProcesses(const std::string& uri);

// "CPU cores over the run: machine M; <group> C (N threads or processes, busiest B), waited W; ..." between two
// snapshots taken `seconds` apart. group_of names the group of one of this process's threads by its name.
std::string cpuReport(const CpuSnapshot& before, const CpuSnapshot& after, double seconds,
                      std::string (*group_of)(const std::string& thread_name));

}  // namespace rams::bench
