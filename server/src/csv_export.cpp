#include "csv_export.hpp"

#include <algorithm>
#include <cstdio>
#include <numbers>

#include "export_meta.hpp"
#include "storage.hpp"

namespace rams::server::rest {

namespace {

// A name as one CSV field (RFC 4180): quoted when it holds a comma, a quote or a line break.
std::string csvField(const std::string& text) {
  if (text.find_first_of(",\"\r\n") == std::string::npos) return text;
  std::string out = "\"";
  for (const char c : text) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + '"';
}

// Pages through the rows by (device, t_ns): each chunk leases a reader, reads on from the last time it wrote
// and returns the reader, so a client that stalls holds no database connection (rows committed meanwhile at
// later times are included).
class StoreCsvCursor : public CsvCursor {
 public:
  StoreCsvCursor(ReaderPool& pool, std::vector<Segment> segments) : pool_(pool), segments_(std::move(segments)) {
    if (!segments_.empty()) resume_ns_ = segments_[0].from_ns;
  }

  bool next(std::string& out, size_t max_bytes) override {
    if (!header_done_) {
      // New columns go last: readers that take the first columns by position keep working.
      out += "device,t_ns,angle_rad,angle_deg,sigma_rad,stationary,bias_radps,status,time_utc,surface\n";
      header_done_ = true;
    }
    if (index_ >= segments_.size()) return false;
    auto lease = pool_.acquire();
    char line[256];
    while (out.size() < max_bytes && index_ < segments_.size()) {
      const auto& segment = segments_[index_];
      // The read transaction ends with the walk, before the lease goes back.
      const bool segment_done = lease.db().forEachMeasurement(
          segment.device_id, resume_ns_, segment.to_ns, [&](const MeasurementRow& row) {
            if (out.size() >= max_bytes) return false;
            const int n = std::snprintf(line, sizeof line, ",%lld,%.17g,%.15g,%.17g,%lld,%.17g,%lld,",
                                        static_cast<long long>(row.t_ns), row.angle_rad,
                                        row.angle_rad * 180.0 / std::numbers::pi, row.sigma_rad,
                                        static_cast<long long>(row.stationary), row.bias_radps,
                                        static_cast<long long>(row.status));
            out += segment.serial;  // serials are checked at ingest to be printable, without commas
            out.append(line, static_cast<size_t>(std::max(n, 0)));
            out += isoUtc(row.t_ns);
            out += ',';
            out += csvField(segment.surface.empty() ? segment.serial : segment.surface);
            out += '\n';
            resume_ns_ = row.t_ns + 1;  // t_ns is unique per device (the primary key)
            return true;
          });
      if (segment_done) {
        ++index_;
        if (index_ < segments_.size()) resume_ns_ = segments_[index_].from_ns;
      }
    }
    return index_ < segments_.size();
  }

 private:
  ReaderPool& pool_;
  std::vector<Segment> segments_;
  size_t index_ = 0;
  int64_t resume_ns_ = 0;  // the next row of segments_[index_] has t_ns >= this
  bool header_done_ = false;
};

}  // namespace

ApiResult csvResult(Call& call, std::vector<Segment> segments, const std::string& filename) {
  Response response{http::status::ok, call.request.version()};
  response.set(http::field::content_type, "text/csv; charset=utf-8");
  response.set(http::field::content_disposition, "attachment; filename=\"" + filename + "\"");
  response.keep_alive(call.request.keep_alive());
  return {std::move(response), std::make_shared<StoreCsvCursor>(call.context.readers, std::move(segments))};
}

}  // namespace rams::server::rest
