#include "rams/host/outbox.hpp"

#include <gtest/gtest.h>

#include <sqlite3.h>

#include <algorithm>
#include <filesystem>

#include "test_directory.hpp"

namespace rams::host {
namespace {

class OutboxTest : public ::testing::Test {
 protected:
  void SetUp() override {
    directory_ = test::freshTestDirectory("rams-outbox");
  }
  void TearDown() override { std::filesystem::remove_all(directory_); }
  OutboxOptions options(std::uint64_t max_bytes = 1ull << 30) {
    return OutboxOptions{directory_ / "outbox.sqlite", max_bytes, false,
                         [](const std::string& device, std::uint64_t seq) {
                           return "empty " + device + " " + std::to_string(seq);
                         }};
  }
  static std::string payload(std::uint64_t seq, std::size_t size = 100) {
    std::string text = "batch " + std::to_string(seq);
    text.resize(size, '.');
    return text;
  }
  std::filesystem::path directory_;
};

TEST_F(OutboxTest, SequenceNumbersArePerDeviceAndSurviveReopenAndAck) {
  {
    Outbox outbox(options());
    EXPECT_EQ(outbox.append("A", 10, [](std::uint64_t seq) { return payload(seq); }), 1u);
    EXPECT_EQ(outbox.append("A", 10, [](std::uint64_t seq) { return payload(seq); }), 2u);
    EXPECT_EQ(outbox.append("B", 5, [](std::uint64_t seq) { return payload(seq); }), 1u);
    EXPECT_EQ(outbox.acknowledge("A", 2), 20u);
    EXPECT_EQ(outbox.storedMeasurements(), 5u);
  }
  Outbox reopened(options());
  EXPECT_EQ(reopened.storedBatches(), 1u);
  EXPECT_EQ(reopened.storedMeasurements(), 5u);
  // All of A's batches were acknowledged and deleted: the next seq must still not be reused.
  EXPECT_EQ(reopened.append("A", 1, [](std::uint64_t seq) { return payload(seq); }), 3u);
  EXPECT_EQ(reopened.lastSeq("B"), 1u);
}

TEST_F(OutboxTest, BatchesComeBackInSeqOrderAndAckIsCumulative) {
  Outbox outbox(options());
  for (int i = 0; i < 10; ++i) outbox.append("A", 3, [](std::uint64_t seq) { return payload(seq); });
  const auto first = outbox.batchesAfter("A", 0, 4);
  ASSERT_EQ(first.size(), 4u);
  for (std::size_t i = 0; i < first.size(); ++i) {
    EXPECT_EQ(first[i].seq, i + 1);
    EXPECT_EQ(first[i].payload, payload(i + 1));
  }
  EXPECT_EQ(outbox.batchesAfter("A", 8, 100).size(), 2u);
  EXPECT_EQ(outbox.acknowledge("A", 7), 21u);
  EXPECT_EQ(outbox.acknowledge("A", 7), 0u);  // repeated ack deletes nothing more
  EXPECT_EQ(outbox.batchesAfter("A", 0, 100).front().seq, 8u);
  EXPECT_EQ(outbox.devicesWithBacklog(), std::vector<std::string>{"A"});
}

TEST_F(OutboxTest, FullOutboxDropsOldestAndCountsExactly) {
  // Each payload is 1000 bytes; room for 10.
  Outbox outbox(options(10'000));
  for (int i = 0; i < 25; ++i) outbox.append("A", 7, [](std::uint64_t seq) { return payload(seq, 1000); });
  EXPECT_LE(outbox.storedBytes(), 10'000u);
  const std::uint64_t stored = outbox.storedMeasurements();
  EXPECT_EQ(outbox.droppedMeasurementsTotal() + stored, 25u * 7);
  const auto drops = outbox.unreportedDrops();
  ASSERT_EQ(drops.size(), 1u);
  EXPECT_EQ(drops[0].measurements, outbox.droppedMeasurementsTotal());
  // Dropped batches stay as empty placeholders so the seq sequence has no gap; the newest keep their data.
  const auto batches = outbox.batchesAfter("A", 0, 100);
  ASSERT_EQ(batches.size(), 25u);
  for (std::size_t i = 0; i < batches.size(); ++i) EXPECT_EQ(batches[i].seq, i + 1);
  EXPECT_EQ(batches.back().payload, payload(25, 1000));
  EXPECT_EQ(batches.front().payload, "empty A 1");
}

TEST_F(OutboxTest, DropCountersSurviveReopen) {
  {
    Outbox outbox(options(3'000));
    for (int i = 0; i < 6; ++i) outbox.append("A", 2, [](std::uint64_t seq) { return payload(seq, 1000); });
  }
  Outbox reopened(options(3'000));
  const auto drops = reopened.unreportedDrops();
  ASSERT_EQ(drops.size(), 1u);
  EXPECT_EQ(drops[0].measurements + reopened.storedMeasurements(), 12u);
}

TEST_F(OutboxTest, EventsStayUntilTheirFenceBatchIsAcknowledged) {
  {
    Outbox outbox(options());
    outbox.append("A", 10, [](std::uint64_t seq) { return payload(seq); });          // seq 1
    EXPECT_EQ(outbox.appendEvent("A", "first"), 2u);                                // fence seq 2
    outbox.append("A", 10, [](std::uint64_t seq) { return payload(seq); });          // seq 3
    EXPECT_EQ(outbox.appendEvent("A", "second"), 4u);
    EXPECT_EQ(outbox.appendEvent("B", "other device"), 1u);
  }
  Outbox reopened(options());
  auto events = reopened.eventsAfter(0, 10);
  ASSERT_EQ(events.size(), 3u);
  EXPECT_EQ(events[0].payload, "first");
  EXPECT_EQ(events[0].fence_seq, 2u);
  EXPECT_EQ(reopened.eventsAfter(events[0].id, 10).size(), 2u);
  // The fences are empty batches in the normal sequence: the server sees no gap.
  const auto batches = reopened.batchesAfter("A", 0, 10);
  ASSERT_EQ(batches.size(), 4u);
  EXPECT_EQ(batches[1].measurements, 0u);
  EXPECT_EQ(batches[1].payload, "empty A 2");
  EXPECT_EQ(reopened.storedMeasurements(), 20u);

  reopened.acknowledge("A", 1);  // before the fence: the event stays
  EXPECT_EQ(reopened.storedEvents(), 3u);
  reopened.acknowledge("A", 3);
  events = reopened.eventsAfter(0, 10);
  ASSERT_EQ(events.size(), 2u);
  EXPECT_EQ(events[0].payload, "second");
  EXPECT_EQ(events[1].payload, "other device");
  reopened.acknowledge("A", 4);
  reopened.acknowledge("B", 1);
  EXPECT_EQ(reopened.storedEvents(), 0u);
  EXPECT_EQ(reopened.storedBatches(), 0u);
}

TEST_F(OutboxTest, DropReportsBecomeFencedEventsAtomically) {
  Outbox outbox(options(1000));
  for (int i = 0; i < 12; ++i) outbox.append("A", 3, [](std::uint64_t seq) { return payload(seq); });
  const auto pending = outbox.unreportedDrops();
  ASSERT_EQ(pending.size(), 1u);
  const auto reported = outbox.reportDrops([](const UnreportedDrop& drop) {
    return "dropped " + std::to_string(drop.measurements);
  });
  ASSERT_EQ(reported.size(), 1u);
  EXPECT_EQ(reported[0].measurements, pending[0].measurements);
  EXPECT_TRUE(outbox.unreportedDrops().empty());
  const auto events = outbox.eventsAfter(0, 10);
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0].payload, "dropped " + std::to_string(pending[0].measurements));
  EXPECT_EQ(events[0].fence_seq, 13u);
  EXPECT_TRUE(outbox.reportDrops([](const UnreportedDrop&) { return std::string("x"); }).empty());
}

TEST_F(OutboxTest, FailedPayloadBuilderLeavesNothingBehind) {
  Outbox outbox(options());
  EXPECT_THROW(outbox.append("A", 1, [](std::uint64_t) -> std::string { throw std::runtime_error("no"); }),
               std::runtime_error);
  EXPECT_EQ(outbox.storedBatches(), 0u);
  EXPECT_EQ(outbox.append("A", 1, [](std::uint64_t seq) { return payload(seq); }), 1u);
}

TEST_F(OutboxTest, PlaceholdersOfDroppedBatchesCountAgainstMaxBytes) {
  // GIVEN a long outage: two devices append 1000-byte batches into room for three
  Outbox outbox(options(3'000));
  std::uint64_t largest = 0;
  for (int i = 0; i < 400; ++i) {
    for (const char* device : {"A", "B"}) {
      outbox.append(device, 7, [](std::uint64_t seq) { return payload(seq, 1000); });
      largest = std::max(largest, outbox.storedBytes());
    }
  }
  // THEN the limit held with every placeholder counted (one run per device, not one row per dropped batch)
  EXPECT_LE(largest, 3'000u);
  EXPECT_EQ(outbox.droppedMeasurementsTotal() + outbox.storedMeasurements(), 800u * 7);
  EXPECT_EQ(outbox.storedBatches(), 800u);
  // AND every seq still goes out, in order: the dropped ones as empty batches
  for (const std::string device : {"A", "B"}) {
    const auto batches = outbox.batchesAfter(device, 0, 1000);
    ASSERT_EQ(batches.size(), 400u) << device;
    for (std::size_t i = 0; i < batches.size(); ++i) ASSERT_EQ(batches[i].seq, i + 1) << device;
    EXPECT_EQ(batches.front().payload, "empty " + device + " 1");
    EXPECT_EQ(batches.front().measurements, 0u);
    EXPECT_EQ(batches.back().payload, payload(400, 1000));
    // A window from inside the run starts where asked.
    const auto window = outbox.batchesAfter(device, 100, 5);
    ASSERT_EQ(window.size(), 5u);
    EXPECT_EQ(window.front().seq, 101u);
    EXPECT_EQ(window.front().payload, "empty " + device + " 101");
  }
  // AND an ack inside the run deletes exactly the acknowledged part
  outbox.acknowledge("A", 250);
  EXPECT_EQ(outbox.storedBatches(), 550u);
  EXPECT_EQ(outbox.batchesAfter("A", 0, 1000).front().seq, 251u);
  EXPECT_EQ(outbox.batchesAfter("A", 0, 1000).size(), 150u);
  const std::uint64_t bytes = outbox.storedBytes();
  Outbox reopened(options(3'000));
  EXPECT_EQ(reopened.storedBatches(), 550u);
  EXPECT_EQ(reopened.storedBytes(), bytes);
}

// Seqs acknowledged and deleted, which the server then says it does not hold, come back as one empty batch each,
// behind their event and before what is still stored; a range that overlaps stored batches changes nothing.
TEST_F(OutboxTest, LostSeqsComeBackEmptyWithTheirEventAndSurviveReopen) {
  {
    Outbox outbox(options());
    for (int i = 0; i < 6; ++i) outbox.append("A", 3, [](std::uint64_t seq) { return payload(seq); });
    outbox.acknowledge("A", 4);
    ASSERT_EQ(outbox.oldestSeq("A"), 5u);
    EXPECT_THROW(outbox.storeLostAsEmpty("A", 2, 5, "overlapping"), std::invalid_argument);
    EXPECT_THROW(outbox.storeLostAsEmpty("B", 1, 1, "never assigned"), std::invalid_argument);
    EXPECT_EQ(outbox.storedBatches(), 2u);
    EXPECT_EQ(outbox.storedEvents(), 0u);
    outbox.storeLostAsEmpty("A", 2, 4, "lost 2..4");
    EXPECT_EQ(outbox.oldestSeq("A"), 2u);
  }
  Outbox reopened(options());
  EXPECT_EQ(reopened.storedBatches(), 6u) << "3 empty, 2 stored, the event's fence";
  EXPECT_EQ(reopened.storedMeasurements(), 6u);
  std::vector<std::uint64_t> seqs;
  std::vector<std::string> payloads;
  for (const auto& batch : reopened.batchesAfter("A", 0, 16)) {
    seqs.push_back(batch.seq);
    payloads.push_back(batch.payload);
  }
  EXPECT_EQ(seqs, (std::vector<std::uint64_t>{2, 3, 4, 5, 6, 7}));
  EXPECT_EQ(payloads[0], "empty A 2");
  EXPECT_EQ(payloads[2], "empty A 4");
  EXPECT_EQ(payloads[3], payload(5));
  const auto events = reopened.eventsAfter(0, 4);
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0].payload, "lost 2..4");
  EXPECT_EQ(events[0].fence_seq, 7u);
  reopened.acknowledge("A", 3);
  EXPECT_EQ(reopened.storedBatches(), 4u);
  EXPECT_EQ(reopened.lastSeq("A"), 7u);
}

TEST_F(OutboxTest, EventIdsAreNeverReusedAfterTheTableEmpties) {
  Outbox outbox(options());
  outbox.appendEvent("A", "first reset");  // fence seq 1
  const auto first = outbox.eventsAfter(0, 10);
  ASSERT_EQ(first.size(), 1u);
  outbox.acknowledge("A", 1);
  EXPECT_EQ(outbox.storedEvents(), 0u);
  // The uplink sends the events after the last id it sent: a reused id would be skipped.
  outbox.appendEvent("A", "second reset");
  const auto next = outbox.eventsAfter(first[0].id, 10);
  ASSERT_EQ(next.size(), 1u);
  EXPECT_EQ(next[0].payload, "second reset");
}

TEST_F(OutboxTest, AnOutboxFromBeforeAutoincrementKeepsItsEventsAndNeverReusesIds) {
  {
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open((directory_ / "outbox.sqlite").c_str(), &db), SQLITE_OK);
    ASSERT_EQ(sqlite3_exec(db,
                           "CREATE TABLE events(id INTEGER PRIMARY KEY, device TEXT NOT NULL, payload TEXT NOT NULL,"
                           " fence_seq INTEGER NOT NULL DEFAULT 0);"
                           "INSERT INTO events VALUES(1, 'A', 'old event', 1)",
                           nullptr, nullptr, nullptr),
              SQLITE_OK);
    sqlite3_close(db);
  }
  Outbox outbox(options());
  const auto old = outbox.eventsAfter(0, 10);
  ASSERT_EQ(old.size(), 1u);
  EXPECT_EQ(old[0].id, 1);
  EXPECT_EQ(old[0].payload, "old event");
  outbox.acknowledge("A", 1);
  outbox.appendEvent("A", "new event");
  const auto next = outbox.eventsAfter(1, 10);
  ASSERT_EQ(next.size(), 1u);
  EXPECT_EQ(next[0].payload, "new event");
}

TEST_F(OutboxTest, TheClockOfTheLastAppendSurvivesARestart) {
  {
    Outbox outbox(options());
    EXPECT_FALSE(outbox.storedClock("A").has_value());
    const DeviceClock first{1'000'000.0, 1.7e18};
    const DeviceClock second{1'020'000.0, 1.7e18 - 4'000.0};
    outbox.append("A", 1, [](std::uint64_t seq) { return payload(seq); }, &first);
    outbox.append("A", 1, [](std::uint64_t seq) { return payload(seq); }, &second);
    outbox.append("A", 1, [](std::uint64_t seq) { return payload(seq); });  // no clock: the last one stays
  }
  Outbox reopened(options());
  const auto clock = reopened.storedClock("A");
  ASSERT_TRUE(clock.has_value());
  EXPECT_EQ(clock->device_us, 1'020'000.0);
  EXPECT_EQ(clock->offset_ns, 1.7e18 - 4'000.0);
  EXPECT_FALSE(reopened.storedClock("B").has_value());
}

}  // namespace
}  // namespace rams::host
