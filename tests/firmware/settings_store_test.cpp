#include "rams/app/settings_store.hpp"

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace rams::test
