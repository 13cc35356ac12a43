// The task hierarchy of one contact structure in preallocated arrays (alma/control/assembly.py):
// each level's active tasks share A (m_e × n), b, C (m_i × n), d; constant entries are written
// once, per-tick entries in place by each task's fill.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "alma/hqp.hpp"
#include "alma/tasks.hpp"

namespace alma {

class LevelAssembly {
 public:
  // Throws std::invalid_argument for bad gains or weights (the tick's fallback reports it).
  LevelAssembly(const std::vector<std::string>& names, const Structure& S, const WbcConfig& cfg,
                const std::vector<std::vector<int>>& limb_cols);
  bool empty() const { return tasks_.empty(); }
  // This tick's rows; throws std::invalid_argument naming a task whose rows are not finite.
  const LevelInput& fill(const Tick& tick);
  // Per task into `out` (indexed like the registry): ‖A ξ − b‖ over its rows, or its worst
  // inequality violation max(C ξ − d, 0) when larger, from the level's report at ξ*.
  void errors(const LevelReport& rep, VectorXd& out) const;  // (a report at the final ξ*)
  void errors(const VectorXd& xi, VectorXd& out) const;
  const std::string& name() const { return name_; }
  // The task owning the level's equality (or inequality) row: (registry index, its row in it).
  std::pair<int, int> row_owner(int row, bool equality) const;
  MatrixXd A, C;
  VectorXd b, d;

 private:
  struct Entry {
    const Task* task;
    int index;  // in the registry (TASK_NAMES)
    View view;
    TaskContext ctx;
  };
  std::vector<Entry> tasks_;
  std::unique_ptr<Structure> S_;  // (the contexts point at it)
  std::string name_;
  bool unit_ = true;
  VectorXd w_eq_, sw_eq_, sw_in_;
  LevelInput input_;
};

// The non-empty levels of the hierarchy for one structure, highest priority first.
std::vector<std::unique_ptr<LevelAssembly>> assemble(const WbcConfig& cfg, const Structure& S,
                                                     const std::vector<std::vector<int>>& limb_cols);

}  // namespace alma
