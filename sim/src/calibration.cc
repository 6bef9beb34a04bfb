#include "notereach/sim/calibration.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include "internal.h"

namespace notereach::sim {
namespace {

using internal::Fmt;

}  // namespace

AffineCalibration::AffineCalibration()
    : A_(Eigen::Matrix2d::Identity()), A_inv_(Eigen::Matrix2d::Identity()), b_(Eigen::Vector2d::Zero()) {}

AffineCalibration::AffineCalibration(const Eigen::Matrix2d& A, const Eigen::Vector2d& b) : A_(A), b_(b) {
  if (!A.allFinite() || !b.allFinite() || !(std::abs(A.determinant()) >= 1e-12)) {
    std::ostringstream msg;
    msg << "AffineCalibration: A = [" << A.row(0) << "; " << A.row(1) << "], b = " << Fmt(b)
        << " is singular or not finite";
    throw std::invalid_argument(msg.str());
  }
  A_inv_ = A.inverse();
}

Eigen::Vector2d AffineCalibration::ToKeyboard(const Eigen::Vector2d& p_R) const { return A_ * p_R + b_; }

Eigen::Vector2d AffineCalibration::ToRobot(const Eigen::Vector2d& p_K) const {
  return A_inv_ * (p_K - b_);
}

AffineCalibration FitAffine(const std::vector<Eigen::Vector2d>& points_R,
                            const std::vector<Eigen::Vector2d>& points_K) {
  if (points_R.size() != points_K.size() || points_R.size() < 3) {
    throw std::invalid_argument("FitAffine: needs ≥ 3 matched points, got " +
                                std::to_string(points_R.size()) + " in R and " +
                                std::to_string(points_K.size()) + " in K");
  }
  const auto n = static_cast<Eigen::Index>(points_R.size());
  // Centre the points for conditioning; solve [p_R − c]ᵀ·Aᵀ = p_K − A·c − b row by row.
  Eigen::Vector2d c_R = Eigen::Vector2d::Zero();
  Eigen::Vector2d c_K = Eigen::Vector2d::Zero();
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto& pr = points_R[static_cast<std::size_t>(i)];
    const auto& pk = points_K[static_cast<std::size_t>(i)];
    if (!pr.allFinite() || !pk.allFinite()) {
      throw std::invalid_argument("FitAffine: point " + std::to_string(i) + " " + Fmt(pr) +
                                  " -> " + Fmt(pk) + " is not finite");
    }
    c_R += pr;
    c_K += pk;
  }
  c_R /= static_cast<double>(n);
  c_K /= static_cast<double>(n);
  Eigen::MatrixXd X(n, 2);
  Eigen::MatrixXd Y(n, 2);
  for (Eigen::Index i = 0; i < n; ++i) {
    X.row(i) = (points_R[static_cast<std::size_t>(i)] - c_R).transpose();
    Y.row(i) = (points_K[static_cast<std::size_t>(i)] - c_K).transpose();
  }
  const Eigen::Matrix2d XtX = X.transpose() * X;
  // Collinear (or coincident) points leave the map undetermined.
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(XtX);
  if (!(eig.eigenvalues()[0] > 1e-12 * std::max(1.0, eig.eigenvalues()[1]) &&
        eig.eigenvalues()[0] > 1e-14)) {
    throw std::invalid_argument("FitAffine: the " + std::to_string(n) +
                                " points in R are collinear; the map is not determined");
  }
  const Eigen::Matrix2d At = X.colPivHouseholderQr().solve(Y);  // Aᵀ
  const Eigen::Matrix2d A = At.transpose();
  const Eigen::Vector2d b = c_K - A * c_R;
  AffineCalibration map(A, b);
  double sum2 = 0;
  double worst = 0;
  for (std::size_t i = 0; i < points_R.size(); ++i) {
    const double e = (map.ToKeyboard(points_R[i]) - points_K[i]).norm();
    sum2 += e * e;
    worst = std::max(worst, e);
  }
  map.residual_rms_m = std::sqrt(sum2 / static_cast<double>(n));
  map.residual_max_m = worst;
  map.num_points = static_cast<int>(n);
  return map;
}

CalibrationResult Calibrate(Controller& controller, std::mt19937_64& rng,
                            const CalibrationOptions& o) {
  const Layout& layout = controller.table().layout();
  if (o.num_random_points < 0 || !(o.corner_inset_m >= 0) ||
      !(2.0 * o.corner_inset_m < std::min(layout.width_m, layout.height_m)) ||
      !(o.dwell_s >= 0) || !std::isfinite(o.dwell_s) || o.max_guidance_reaches < 1 ||
      !(o.guidance_tolerance_m >= 0)) {
    std::ostringstream msg;
    msg << "Calibrate: invalid options (num_random_points " << o.num_random_points
        << ", corner_inset_m " << o.corner_inset_m << ", dwell_s " << o.dwell_s << ")";
    throw std::invalid_argument(msg.str());
  }
  const double in = o.corner_inset_m;
  std::vector<Eigen::Vector2d> targets_K = {
      {in, in}, {layout.width_m - in, in}, {layout.width_m - in, layout.height_m - in},
      {in, layout.height_m - in}};
  std::uniform_real_distribution<double> ux(in, layout.width_m - in);
  std::uniform_real_distribution<double> uy(in, layout.height_m - in);
  for (int i = 0; i < o.num_random_points; ++i) {
    const double x = ux(rng);
    const double y = uy(rng);
    targets_K.emplace_back(x, y);
  }
  CalibrationResult result;
  const Eigen::Matrix2d R_RK_guess = o.X_RK_guess.linear();
  for (const Eigen::Vector2d& target_K : targets_K) {
    Eigen::Vector2d command_R = o.X_RK_guess * target_K;
    Eigen::Vector2d touch_K = Eigen::Vector2d::Zero();
    for (int g = 0; g < o.max_guidance_reaches; ++g) {
      controller.Reach(command_R, o.movement_time_s, rng);
      controller.Wait(o.dwell_s);
      touch_K = controller.table().Touch(controller.arm().p_RF().head<2>(), rng);
      if ((touch_K - target_K).norm() <= o.guidance_tolerance_m) break;
      // A correction that would leave the table is halved until it does not (with a poor guess
      // of the rotation the full step overshoots: Reach threw and such a world could not be built).
      Eigen::Vector2d step_R = R_RK_guess * (target_K - touch_K);
      while (!controller.table().OnSurface(command_R + step_R) && step_R.norm() > 1e-4) step_R *= 0.5;
      if (!controller.table().OnSurface(command_R + step_R)) break;
      command_R += step_R;
    }
    result.points_R.push_back(controller.EstimateFingertip());
    result.points_K.push_back(touch_K);
  }
  result.map = FitAffine(result.points_R, result.points_K);
  return result;
}

ReachResult ReachKeyboard(Controller& controller, const AffineCalibration& calibration,
                          const Eigen::Vector2d& p_KG, double movement_time_s,
                          std::mt19937_64& rng) {
  if (!controller.table().oracle().OnKeyboard(p_KG)) {
    const Layout& l = controller.table().layout();
    std::ostringstream msg;
    msg << "ReachKeyboard: goal " << Fmt(p_KG) << " (K) is not on the keyboard [0, " << l.width_m
        << "] × [0, " << l.height_m << "] m";
    throw std::invalid_argument(msg.str());
  }
  return controller.Reach(calibration.ToRobot(p_KG), movement_time_s, rng);
}

double DistanceOutsideKeyboard(const Layout& layout, const Eigen::Vector2d& p_K) {
  if (!p_K.allFinite()) return std::numeric_limits<double>::infinity();
  const double dx = std::max({0.0, -p_K.x(), p_K.x() - layout.width_m});
  const double dy = std::max({0.0, -p_K.y(), p_K.y() - layout.height_m});
  return std::hypot(dx, dy);
}

Eigen::Vector2d ClampCommand(const Layout& layout, const Eigen::Vector2d& p_K, double margin_m) {
  if (!p_K.allFinite() || !(margin_m >= 0)) {
    std::ostringstream msg;
    msg << "ClampCommand: point " << Fmt(p_K) << " and margin " << margin_m
        << " m must be finite, the margin non-negative";
    throw std::invalid_argument(msg.str());
  }
  const Eigen::Vector2d on(std::clamp(p_K.x(), 0.0, layout.width_m), std::clamp(p_K.y(), 0.0, layout.height_m));
  const Eigen::Vector2d out = p_K - on;
  const double d = out.norm();
  return d <= margin_m ? p_K : Eigen::Vector2d(on + (margin_m / d) * out);
}

Eigen::Vector2d ClampCommand(const Controller& controller, const AffineCalibration& calibration,
                             const Eigen::Vector2d& p_K, double margin_m) {
  const Layout& l = controller.table().layout();
  const auto accepts = [&](const Eigen::Vector2d& q) { return controller.Accepts(calibration.ToRobot(q)); };
  // The last point of the segment from `from` (accepted) towards `to` that is accepted, to 0.1 mm.
  const auto bisect = [&](const Eigen::Vector2d& from, const Eigen::Vector2d& to) {
    double lo = 0, hi = 1;
    while ((hi - lo) * (to - from).norm() > 1e-4) {
      const double mid = 0.5 * (lo + hi);
      (accepts(from + mid * (to - from)) ? lo : hi) = mid;
    }
    return Eigen::Vector2d(from + lo * (to - from));
  };
  const Eigen::Vector2d p = ClampCommand(l, p_K, margin_m);
  if (accepts(p)) return p;
  const Eigen::Vector2d on(std::clamp(p.x(), 0.0, l.width_m), std::clamp(p.y(), 0.0, l.height_m));
  if (accepts(on)) return bisect(on, p);
  // Even the keyboard point is refused: where the arm model is centimetres off (a corner of some
  // worlds), the controller's check of the nominal goal against the table fails. Pull it towards
  // the keyboard's centre until accepted.
  const Eigen::Vector2d centre(0.5 * l.width_m, 0.5 * l.height_m);
  if (!accepts(centre)) return p;  // Reach will say why
  return bisect(centre, on);
}

ReachResult ReachKeyboardCommand(Controller& controller, const AffineCalibration& calibration,
                                 const Eigen::Vector2d& p_KC, double movement_time_s,
                                 double margin_m, std::mt19937_64& rng) {
  const Table& table = controller.table();
  const Layout& l = table.layout();
  const double surface = table.options().surface_margin_m;
  if (!(margin_m >= 0 && margin_m <= surface)) {
    std::ostringstream msg;
    msg << "ReachKeyboardCommand: command margin " << margin_m << " m must lie in [0, " << surface
        << "] m (the table surface beyond the keyboard)";
    throw std::invalid_argument(msg.str());
  }
  const double outside = DistanceOutsideKeyboard(l, p_KC);
  if (!(outside <= margin_m + 1e-9)) {
    std::ostringstream msg;
    msg << "ReachKeyboardCommand: command " << Fmt(p_KC) << " (K) lies " << outside
        << " m outside the keyboard [0, " << l.width_m << "] × [0, " << l.height_m
        << "] m, beyond the command margin " << margin_m << " m";
    throw std::invalid_argument(msg.str());
  }
  const Eigen::Vector2d p_RC = calibration.ToRobot(p_KC);
  if (outside > 0 && !controller.Accepts(p_RC)) {
    std::ostringstream msg;
    msg << "ReachKeyboardCommand: command " << Fmt(p_KC) << " (K), " << outside
        << " m outside the keyboard (within the margin " << margin_m
        << " m), maps to the goal " << Fmt(p_RC) << " (R), which the controller refuses (off the table or out of reach)";
    throw std::invalid_argument(msg.str());
  }
  return controller.Reach(p_RC, movement_time_s, rng);
}

}  // namespace notereach::sim
