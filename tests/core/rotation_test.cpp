// Eq. 2, the §2.1 sign convention and the angle helpers.
#include <random>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "rams/core/rotation.hpp"

namespace rams::core {
namespace {

template <class S> class RotationTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(RotationTest, Scalars);

TYPED_TEST(RotationTest, GivenRandomAxisAngle_WhenBuildingEq2_ThenItEqualsEigenAngleAxis) {
  using S = TypeParam;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  const S tolerance = std::is_same_v<S, float> ? S(2e-6) : S(1e-14);
  for (int i = 0; i < 200; ++i) {
    const Vector3<S> axis = Vector3<double>(u(rng), u(rng), u(rng)).normalized().cast<S>();
    const S theta = S(4 * u(rng));
    const Matrix3<S> expected = Eigen::AngleAxis<S>(theta, axis).toRotationMatrix();
    EXPECT_LT((rotationMatrix(theta, axis) - expected).cwiseAbs().maxCoeff(), tolerance) << "i=" << i;
    const Vector3<S> x = Vector3<double>(u(rng), u(rng), u(rng)).cast<S>();
    EXPECT_LT((rotateBack(theta, axis, x) - expected.transpose() * x).cwiseAbs().maxCoeff(), tolerance * 4);
  }
}

TYPED_TEST(RotationTest, GivenReadingsRotatedByEq16_WhenAskingTheAngle_ThenTheSignedAngleComesBack) {
  using S = TypeParam;
  const Vector3<S> v = Vector3<S>(S(0.3), S(0.9), S(-0.2)).normalized();
  const Vector3<S> a0(S(1), S(-2), S(9.5));
  for (double deg : {-179.5, -90.0, -10.0, 0.01, 45.0, 179.5}) {
    const S theta = degrees(S(deg));
    const Vector3<S> a = rotateBack(theta, v, a0);
    EXPECT_NEAR(angleAbout<S>(v, a0, a), theta, S(1e-5)) << deg;
  }
}

TEST(SignConvention, GivenAxesInEveryOctant_WhenCanonicalised_ThenXIsNonNegativeAndYPositiveWhenXIsZero) {
  EXPECT_EQ(canonicalAxis<double>(Vector3<double>(-0.6, 0.8, 0)), Vector3<double>(0.6, -0.8, 0));
  EXPECT_EQ(canonicalAxis<double>(Vector3<double>(0.6, -0.8, 0)), Vector3<double>(0.6, -0.8, 0));
  EXPECT_EQ(canonicalAxis<double>(Vector3<double>(0, -1, 0)), Vector3<double>(0, 1, 0));
  EXPECT_EQ(canonicalAxis<double>(Vector3<double>(0, 0.6, -0.8)), Vector3<double>(0, 0.6, -0.8));
  EXPECT_EQ(canonicalAxis<double>(Vector3<double>(0, 0, -1)), Vector3<double>(0, 0, 1));
}

TEST(WrapAngle, GivenAnglesAroundTheCut_WhenWrapped_ThenTheyLieInMinusPiExclusiveToPiInclusive) {
  EXPECT_DOUBLE_EQ(wrapAngle(pi<double>), pi<double>);
  EXPECT_DOUBLE_EQ(wrapAngle(-pi<double>), pi<double>);
  EXPECT_NEAR(wrapAngle(3 * pi<double> + 0.1), -pi<double> + 0.1, 1e-12);
  EXPECT_NEAR(wrapAngle(-0.25), -0.25, 1e-15);
}

}  // namespace
}  // namespace rams::core
