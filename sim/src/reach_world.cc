#include "notereach/sim/reach_world.h"

#include <utility>

namespace notereach::sim {

ReachWorld::ReachWorld(ReachWorldOptions options) : options_(std::move(options)), rng_(options_.seed) {
  if (options_.miscalibrated) {
    miscalibration_ = DrawMiscalibration(options_.miscalibration_scale, rng_);
  }
  table_ = std::make_unique<Table>(options_.layout,
                                   DesignTablePose() * options_.table_placement_error,
                                   options_.table);
  ArmOptions arm_options = options_.arm;
  arm_options.geometry = ApplyMiscalibration(options_.controller.nominal, miscalibration_);
  arm_ = std::make_unique<Arm>(arm_options);
  controller_ = std::make_unique<Controller>(*arm_, *table_, options_.controller);
  calibration_ = Calibrate(*controller_, rng_, options_.calibration);
}

ReachResult ReachWorld::Reach(const Eigen::Vector2d& p_KG, double movement_time_s) {
  return ReachKeyboard(*controller_, calibration_.map, p_KG, movement_time_s, rng_);
}

Eigen::Vector2d ReachWorld::ClampCommand(const Eigen::Vector2d& p_KC, double margin_m) const {
  return sim::ClampCommand(*controller_, calibration_.map, p_KC, margin_m);
}

ReachResult ReachWorld::Command(const Eigen::Vector2d& p_KC, double movement_time_s, double margin_m) {
  return ReachKeyboardCommand(*controller_, calibration_.map, p_KC, movement_time_s, margin_m, rng_);
}

}  // namespace notereach::sim
