#pragma once

// A ready-made reaching world: the table with the keyboard at a true pose, a miscalibrated arm,
// its controller (which knows only the design) and the table calibration, all from one seed.
// What the CLI (`notereach world reach`) and the experiments need to make reaches in K.

#include <cstdint>
#include <memory>
#include <random>

#include "notereach/sim/arm.h"
#include "notereach/sim/calibration.h"
#include "notereach/sim/controller.h"
#include "notereach/sim/keyboard.h"
#include "notereach/sim/table.h"

namespace notereach::sim {

/// Options of a ReachWorld; the defaults are the world issue 3's acceptance is measured on.
struct ReachWorldOptions {
  /// Seeds the one generator that draws the miscalibration, the calibration points and every
  /// touch noise. Same seed and options → bit-identical results on the same binary.
  std::uint64_t seed = 1;
  Layout layout = Unimodal();
  /// Draw a Miscalibration from `miscalibration_scale` (true) or use a perfect arm (false).
  bool miscalibrated = true;
  MiscalibrationScale miscalibration_scale;
  /// How the true keyboard pose differs from DesignTablePose(): X_RK = design · this.
  /// Default: 0.01 rad and (3, −2) mm, a table placed by hand.
  PlanarPose table_placement_error = MakePlanarPose(0.01, Eigen::Vector2d(0.003, -0.002));
  TableOptions table;
  /// Physics; its `geometry` is replaced by the design with the drawn miscalibration.
  ArmOptions arm;
  ControllerOptions controller;
  CalibrationOptions calibration;
};

/// Table, arm, controller and calibration, built and calibrated in the constructor.
/// Not copyable or movable (the controller refers to the arm and table); hold it by pointer.
class ReachWorld {
 public:
  /// Builds the world and runs Calibrate(). Throws std::invalid_argument on invalid options.
  explicit ReachWorld(ReachWorldOptions options = {});
  ReachWorld(const ReachWorld&) = delete;
  ReachWorld& operator=(const ReachWorld&) = delete;

  const ReachWorldOptions& options() const { return options_; }
  const Miscalibration& miscalibration() const { return miscalibration_; }
  const Table& table() const { return *table_; }
  Arm& arm() { return *arm_; }
  Controller& controller() { return *controller_; }
  const CalibrationResult& calibration() const { return calibration_; }
  std::mt19937_64& rng() { return rng_; }

  /// ReachKeyboard() through this world's calibration and generator.
  ReachResult Reach(const Eigen::Vector2d& p_KG, double movement_time_s);
  /// ReachKeyboardCommand(): a command up to margin_m outside the keyboard.
  ReachResult Command(const Eigen::Vector2d& p_KC, double movement_time_s, double margin_m);
  /// ClampCommand() with this world's controller and calibration.
  Eigen::Vector2d ClampCommand(const Eigen::Vector2d& p_KC, double margin_m) const;

 private:
  ReachWorldOptions options_;
  std::mt19937_64 rng_;
  Miscalibration miscalibration_;
  std::unique_ptr<Table> table_;
  std::unique_ptr<Arm> arm_;
  std::unique_ptr<Controller> controller_;
  CalibrationResult calibration_;
};

}  // namespace notereach::sim
