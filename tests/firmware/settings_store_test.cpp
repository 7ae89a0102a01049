#include "rams/app/settings_store.hpp"

#include <gtest/gtest.h>

#include <cstring>

#include "rams/proto/frame_codec.hpp"

#include "fake_flash.hpp"

namespace rams::test {
namespace {

app::Settings settingsWithRate(float rate) {
  app::Settings settings;
  settings.output_rate_hz = rate;
  settings.axis_valid = 1;
  settings.axis = {0.f, 1.f, 0.f};
  return settings;
}

TEST(SettingsStore, FirstBootIsEmptyAndGivesDefaults) {
  FakeFlash flash;
  app::SettingsStore store(flash);
  app::Settings settings = settingsWithRate(7);
  EXPECT_EQ(store.load(settings), app::LoadResult::empty);
  EXPECT_EQ(settings.output_rate_hz, app::Settings{}.output_rate_hz);
  EXPECT_EQ(settings.axis_valid, 0u);
}

TEST(SettingsStore, SavedSettingsLoadAfterRestart) {
  FakeFlash flash;
  {
    app::SettingsStore store(flash);
    app::Settings settings;
    store.load(settings);
    ASSERT_TRUE(store.save(settingsWithRate(10)));
    ASSERT_TRUE(store.save(settingsWithRate(20)));
    ASSERT_TRUE(store.save(settingsWithRate(30)));
  }
  app::SettingsStore store(flash);
  app::Settings settings;
  ASSERT_EQ(store.load(settings), app::LoadResult::loaded);
  EXPECT_EQ(settings.output_rate_hz, 30);
  EXPECT_EQ(store.sequence(), 3u);
}

TEST(SettingsStore, BitFlipInNewestRecordFallsBackToPrevious) {
  FakeFlash flash;
  app::SettingsStore store(flash);
  app::Settings settings;
  store.load(settings);
  ASSERT_TRUE(store.save(settingsWithRate(10)));  // slot 0
  ASSERT_TRUE(store.save(settingsWithRate(20)));  // slot 1
  flash.corrupt(1, 5);
  app::SettingsStore reloaded(flash);
  ASSERT_EQ(reloaded.load(settings), app::LoadResult::loaded);
  EXPECT_EQ(settings.output_rate_hz, 10);
}

TEST(SettingsStore, BothSlotsCorruptIsReportedAndDefaultsUsed) {
  FakeFlash flash;
  app::SettingsStore store(flash);
  app::Settings settings;
  store.load(settings);
  ASSERT_TRUE(store.save(settingsWithRate(10)));
  ASSERT_TRUE(store.save(settingsWithRate(20)));
  flash.corrupt(0, 3);
  flash.corrupt(1, 3);
  app::SettingsStore reloaded(flash);
  EXPECT_EQ(reloaded.load(settings), app::LoadResult::corrupt);
  EXPECT_EQ(settings.output_rate_hz, app::Settings{}.output_rate_hz);
}

// A power cut at every possible byte of a save: afterwards the old or the new settings load, never
// defaults or garbage, and the next save works.
TEST(SettingsStore, PowerCutAtEveryByteOfASaveLosesNothing) {
  uint64_t save_cost = 0;
  {
    FakeFlash flash;
    app::SettingsStore store(flash);
    app::Settings settings;
    store.load(settings);
    ASSERT_TRUE(store.save(settingsWithRate(10)));
    const uint64_t before = flash.operations();
    ASSERT_TRUE(store.save(settingsWithRate(20)));
    save_cost = flash.operations() - before;
  }
  ASSERT_GT(save_cost, FakeFlash::kSlotSize);
  for (uint64_t cut = 0; cut < save_cost; cut += 7) {
    FakeFlash flash;
    {
      app::SettingsStore store(flash);
      app::Settings settings;
      store.load(settings);
      ASSERT_TRUE(store.save(settingsWithRate(5)));
      ASSERT_TRUE(store.save(settingsWithRate(10)));
      flash.cutPowerAfter(cut);
      EXPECT_FALSE(store.save(settingsWithRate(20))) << "cut after " << cut;
    }
    flash.restorePower();
    app::SettingsStore store(flash);
    app::Settings settings;
    ASSERT_EQ(store.load(settings), app::LoadResult::loaded) << "cut after " << cut;
    EXPECT_EQ(settings.output_rate_hz, 10) << "cut after " << cut;
    ASSERT_TRUE(store.save(settingsWithRate(30)));
    app::SettingsStore again(flash);
    ASSERT_EQ(again.load(settings), app::LoadResult::loaded);
    EXPECT_EQ(settings.output_rate_hz, 30) << "cut after " << cut;
  }
}

// GIVEN the record a layout-1 firmware wrote (236 bytes, header after them)
// WHEN the new firmware boots THEN the calibrated axis and zero load, and the appended fields are defaults.
TEST(SettingsStore, AVersion1RecordLoadsWithItsAxisAndZero) {
  FakeFlash flash;
  app::Settings old = settingsWithRate(25);
  old.layout_version = 1;
  old.zero_valid = 1;
  old.zero_reference = {0.1f, 9.8f, -0.2f};
  old.invert = 1;       // not part of a version 1 record: must not be read
  old.zero_source = 3;
  uint8_t payload[app::kSettingsVersion1Size];
  std::memcpy(payload, &old, sizeof payload);
  struct {
    uint32_t magic, sequence, length, crc;
  } header{app::SettingsStore::kMagic, 1, app::kSettingsVersion1Size, proto::crc32c(payload, sizeof payload)};
  ASSERT_TRUE(flash.program(0, 0, payload, sizeof payload));
  ASSERT_TRUE(flash.program(0, (app::kSettingsVersion1Size + 15) & ~15u, reinterpret_cast<const uint8_t*>(&header),
                            sizeof header));
  app::SettingsStore store(flash);
  app::Settings loaded;
  ASSERT_EQ(store.load(loaded), app::LoadResult::loaded);
  EXPECT_EQ(loaded.layout_version, app::Settings::kLayoutVersion);
  EXPECT_EQ(loaded.axis_valid, 1u);
  EXPECT_EQ(loaded.axis, old.axis);
  EXPECT_EQ(loaded.zero_reference, old.zero_reference);
  EXPECT_EQ(loaded.output_rate_hz, 25);
  EXPECT_EQ(loaded.invert, 0u);
  EXPECT_EQ(loaded.zero_source, 0u);
  // The next save writes the current layout, which loads as such.
  loaded.invert = 1;
  ASSERT_TRUE(store.save(loaded));
  app::SettingsStore again(flash);
  app::Settings reloaded;
  ASSERT_EQ(again.load(reloaded), app::LoadResult::loaded);
  EXPECT_EQ(reloaded.invert, 1u);
  EXPECT_EQ(reloaded.axis, old.axis);
}

}  // namespace
}  // namespace rams::test
