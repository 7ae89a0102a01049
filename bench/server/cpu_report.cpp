#include "cpu_report.hpp"

#include <unistd.h>

#include <pqxx/pqxx>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace rams::bench {

namespace {

// dir: /proc/<pid> or /proc/self/task/<tid>. schedstat: ns on a CPU, ns waiting on a run queue; stat: the name
// (comm) and the parent's pid. A process or thread that is gone reads as zero.
Usage usageOf(const std::string& dir, std::string* name = nullptr, long* parent = nullptr) {
  Usage usage;
  std::ifstream schedstat(dir + "/schedstat");
  unsigned long long on_cpu = 0, waited = 0;
  if (schedstat >> on_cpu >> waited) usage = {static_cast<double>(on_cpu) * 1e-9, static_cast<double>(waited) * 1e-9};
  if (name || parent) {
    std::ifstream stat(dir + "/stat");
    std::string text;
    std::getline(stat, text);
    const size_t open = text.find('('), close = text.rfind(')');
    if (open != std::string::npos && close != std::string::npos && close + 2 < text.size()) {
      if (name) *name = text.substr(open + 1, close - open - 1);
      std::istringstream fields(text.substr(close + 2));  // field 3 (state), then 4 (ppid)
      std::string state;
      long ppid = 0;
      if (fields >> state >> ppid && parent) *parent = ppid;
    }
  }
  return usage;
}

double machineBusySeconds() {
  std::ifstream in("/proc/stat");
  std::string cpu;
  in >> cpu;
  std::vector<unsigned long long> ticks;
  for (unsigned long long value; ticks.size() < 8 && in >> value;) ticks.push_back(value);
  unsigned long long busy = 0;
  for (size_t i = 0; i < ticks.size(); ++i) {
    if (i != 3 && i != 4) busy += ticks[i];  // idle, iowait
  }
  return static_cast<double>(busy) / static_cast<double>(::sysconf(_SC_CLK_TCK));
}

}  // namespace

std::vector<long> postgresProcesses(const std::string& uri) {
  pqxx::connection connection(uri);
  pqxx::nontransaction work(connection);
  const long backend = work.exec1("SELECT pg_backend_pid()")[0].as<long>();
  long postmaster = 0;
  usageOf("/proc/" + std::to_string(backend), nullptr, &postmaster);
  std::vector<long> pids{postmaster};
  for (const auto& entry : std::filesystem::directory_iterator("/proc")) {
    const std::string pid = entry.path().filename().string();
    if (pid.find_first_not_of("0123456789") != std::string::npos || std::stol(pid) == backend) continue;
    long parent = 0;
    usageOf(entry.path().string(), nullptr, &parent);
    if (parent == postmaster) pids.push_back(std::stol(pid));
  }
  return pids;
}

namespace {
// Every thread of a process (schedstat of /proc/<pid> is its main thread's only; NATS nodes have many).
Usage processUsage(long pid) {
  Usage total;
  std::error_code error;
  for (const auto& entry : std::filesystem::directory_iterator("/proc/" + std::to_string(pid) + "/task", error)) {
    const Usage thread = usageOf(entry.path().string());
    total.cpu_s += thread.cpu_s;
    total.waited_s += thread.waited_s;
  }
  return total;
}
}  // namespace

CpuSnapshot cpuSnapshot(const ProcessGroups& processes) {
  CpuSnapshot snapshot;
  for (const auto& entry : std::filesystem::directory_iterator("/proc/self/task")) {
    std::string name;
    const Usage usage = usageOf(entry.path().string(), &name);
    snapshot.threads[entry.path().filename().string()] = {name, usage};
  }
  for (const auto& [group, pids] : processes) {
    for (const long pid : pids) snapshot.processes[group][pid] = processUsage(pid);
  }
  snapshot.machine_busy_s = machineBusySeconds();
  return snapshot;
}

std::string cpuReport(const CpuSnapshot& before, const CpuSnapshot& after, double seconds,
                      std::string (*group_of)(const std::string& thread_name)) {
  struct Group {
    double cpu = 0, busiest = 0, waited = 0;
    int count = 0;
  };
  std::map<std::string, Group> groups;
  const auto add = [&](const std::string& group, const Usage& now, const Usage& was) {
    auto& g = groups[group];
    g.cpu += now.cpu_s - was.cpu_s;
    g.busiest = std::max(g.busiest, now.cpu_s - was.cpu_s);
    g.waited += now.waited_s - was.waited_s;
    ++g.count;
  };
  for (const auto& [tid, thread] : after.threads) {
    const auto was = before.threads.find(tid);
    add(group_of(thread.first), thread.second, was == before.threads.end() ? Usage{} : was->second.second);
  }
  for (const auto& [group, pids] : after.processes) {
    for (const auto& [pid, usage] : pids) add(group, usage, before.processes.at(group).at(pid));
  }
  std::ostringstream text;
  text.setf(std::ios::fixed);
  text.precision(2);
  text << "CPU cores over the run: machine " << (after.machine_busy_s - before.machine_busy_s) / seconds;
  for (const auto& [name, g] : groups) {
    text << "; " << name << " " << g.cpu / seconds << " (" << g.count << ", busiest " << g.busiest / seconds
         << "), waited " << g.waited / seconds;
  }
  return text.str();
}

}  // namespace rams::bench
