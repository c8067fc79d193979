#pragma once
// Which physical effect is missing: a catalogue of named families of candidate terms over the
// model's own variables, ranked by how much of each equation's remaining residual they explain
// (the error reduction ratio after orthogonalising against the equation's active terms) and
// confirmed by an information criterion of the refitted equation on held-out rows, so that noise
// does not win. The second half of `sindy diagnose`.
//
// Error reduction ratio (Billings, Korenberg & Chen, Int. J. Control 48:193, 1988), here taken
// relative to the residual: with Θ_S the active terms of equation i, P the projection onto the
// complement of span(Θ_S), r = P·y and φ⊥ = P·φ,
//   ERR(φ) = (φ⊥ᵀ r)² / (φ⊥ᵀ φ⊥ · rᵀ r)  ∈ [0, 1],
// the share of the equation's least-squares residual that adding φ removes.

#include <Eigen/Core>
#include <limits>
#include <optional>
#include <ostream>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "sysid/model.hpp"
#include "validation/residuals.hpp"

namespace validation {

/// The families of the catalogue.
enum class EffectFamily {
  kViscous,        // v: viscous damping
  kCoulomb,        // sign(v): dry friction
  kSmoothCoulomb,  // tanh(v/ε): dry friction smoothed over ε = 0.05·RMS(v)
  kStribeck,       // sign(v)·exp(−(v/v_s)²), v_s = 0.2·RMS(v): friction that falls with speed
  kDrag,           // v·|v|: quadratic drag
  kBias,           // 1: a constant bias or offset
  kStiffness,      // x³: a hardening or softening spring
  kGravity,        // sin(x), cos(x): gravity in a rotated frame
  kDeadzone,       // clip(u, −d, d) = (|u + d| − |u − d|)/2: what a dead band removes
  kSaturation,     // u − clip(u, −c, c): what an actuator limit removes
  kDelay,          // u[k − L]: the control acting L samples late
  kUser,           // a term the user supplied
  kForm,           // a power or product of the variables the residual depends on (outside the
                   // catalogue: validation::Diagnose proposes them for a structured residual)
};
/// The effect's name: "viscous", "coulomb" (for both forms of dry friction), "stribeck", "drag",
/// "bias", "stiffness", "gravity", "deadzone", "saturation", "delay", "user", "form".
const char* ToString(EffectFamily family);
std::ostream& operator<<(std::ostream& os, EffectFamily family);

/// How the information criterion penalises a term.
enum class InformationCriterion { kBic, kAicc };
const char* ToString(InformationCriterion criterion);  // "BIC", "AICc"
/// "bic" or "aicc" (any case); throws std::invalid_argument "'x': expected bic or aicc".
InformationCriterion ParseInformationCriterion(std::string_view text);

/// Options of RankEffects.
/// What a state physically is, which decides the effects proposed for it: friction and drag act
/// on rates, stiffness on positions and angles, gravity in a rotated frame (sin, cos) on angles
/// only (a linear axis in metres has no cos x).
enum class VariableRole { kAngle, kPosition, kRate };
const char* ToString(VariableRole role);  // "angle", "position", "rate"
/// "angle", "position" or "rate"; throws std::invalid_argument "'x': expected angle, position or
/// rate".
VariableRole ParseVariableRole(std::string_view text);
/// Roles declared in a data file's leading comments (sysid::Table::leading_comments): lines
/// "role: NAME=ROLE, NAME=ROLE" (or "roles: ..."); other comments are ignored. Throws
/// std::invalid_argument "SOURCE:LINE: ..." naming the item for a malformed one or an unknown
/// role.
std::vector<std::pair<std::string, VariableRole>> RolesFromComments(
    const std::vector<std::pair<long, std::string>>& comments, const std::string& source);

struct EffectOptions {
  /// Held-out rows: blocks of `block_length` consecutive rows, every 4th block held out (25%),
  /// so the held-out rows cover the whole record; >= 2.
  long block_length = 100;
  /// Input delays tried: 1..max_delay samples; >= 0 (0: no delay candidates).
  int max_delay = 5;
  /// The criterion compared on the held-out rows.
  InformationCriterion criterion = InformationCriterion::kBic;
  /// A candidate is significant when the criterion of the refitted equation on the held-out rows
  /// falls by more than this (10: "very strong" evidence on the Kass & Raftery scale) ...
  double min_criterion_drop = 10.0;
  /// ... and the held-out RMS residual falls by at least this fraction (dimensionless, in [0, 1)),
  /// so that an effect must matter, not only be detectable.
  double min_improvement = 0.01;
  /// Extra candidate terms (expressions over the model's variables), family kUser.
  std::vector<std::string> user_terms;
  /// Terms outside the catalogue, family kForm (validation::Diagnose fills it from the residual's
  /// structure): scored like every candidate. A form whose term the catalogue or a user term
  /// already proposes is dropped (it is that candidate).
  std::vector<std::string> form_terms;
  /// Equations for which no effect is proposed (identities by construction, residuals at
  /// rounding level: validation::Diagnose fills it), by state name.
  std::vector<std::string> skip_states;
  /// Declared roles of states (CLI `--role NAME=angle|position|rate`). A state without one is a
  /// rate when the model's kinematics make it one (an equation x' = c·v), a position or angle when
  /// it is the x of such an equation, else unknown (every family).
  std::vector<std::pair<std::string, VariableRole>> roles;
  /// Throws std::invalid_argument naming the first field out of range (and a role for a name
  /// that is not a state, at EffectCatalogue).
  void Validate() const;
};

/// One candidate term for one equation, scored.
struct EffectCandidate {
  std::string state;  // the equation it enters
  int state_index = 0;
  EffectFamily family = EffectFamily::kUser;
  std::string label;     // "coulomb friction in theta_dot", "input delay of 2 samples on u"
  std::string term;      // the expression to add ("sign(theta_dot)"), or "u[k-2]" for a delay
  std::string variable;  // the model variable the family was built on
  int lag = 0;           // delay candidates: L [samples]
  double err = 0.0;      // error reduction ratio (see the top of this header)
  /// Its coefficient in the least-squares refit of the equation's active terms plus this term on
  /// every row (units of the target per unit of the term).
  double coefficient = 0.0;
  /// Held-out RMS residual of the refitted equation without and with the term (units of the
  /// target): the predicted error after adding it.
  double error_before = 0.0;
  double error_after = 0.0;
  /// criterion(with) − criterion(without) on the held-out rows (negative: the term helps),
  /// with the log-likelihood scaled to the effective sample size of the correlated residual.
  double criterion_change = 0.0;
  bool significant = false;
  /// The check by simulation (validation::Diagnose, for the first significant candidates): the
  /// held-out rows' k-step and free-run error of the model without and with the refitted term,
  /// each the RMS over states of RMSE/std (dimensionless; NaN when not checked). +1: neither got
  /// worse (confirmed); −1: the term lowers the criterion but raises a simulation error
  /// (refuted: shown as such and never ranked first); 0: not checked.
  int simulation_check = 0;
  int check_horizon = 0;  // k of the k-step error [samples]
  double k_step_before = std::numeric_limits<double>::quiet_NaN();
  double k_step_after = std::numeric_limits<double>::quiet_NaN();
  double free_run_before = std::numeric_limits<double>::quiet_NaN();
  double free_run_after = std::numeric_limits<double>::quiet_NaN();
};

/// The ranking of every candidate.
struct EffectRanking {
  /// Best first: significant before not, then by ERR.
  std::vector<EffectCandidate> candidates;
  InformationCriterion criterion = InformationCriterion::kBic;
  long training_rows = 0;
  long held_out_rows = 0;
  /// Per equation, the first-ranked candidate (index into `candidates`), or nullopt.
  std::optional<std::size_t> best_for(const std::string& state) const;
  /// The first significant candidate that the simulation check did not refute, if any.
  std::optional<std::size_t> winner() const;
  /// The other significant candidates, not refuted by simulation, that tie with the winner: their held-out criterion change
  /// is within `margin` of the winner's (10: below "very strong" evidence on the Kass & Raftery
  /// scale, so the data do not decide between them). Empty without a winner.
  std::vector<std::size_t> ties(double margin = 10.0) const;
};

/// The catalogue's candidates for `model` (families over the states, plus the control families,
/// the delays and the user terms), without their scores. Terms already active in an equation are
/// left out of it. When a continuous model shows its kinematics (an equation x' = c·v whose one
/// term is another state v), x is taken as a position and v as a velocity: the friction and drag
/// families are built on velocities only, stiffness and gravity on positions only; a state of
/// neither kind gets every family. Throws std::invalid_argument for a user term that does not parse
/// or names an unknown variable.
std::vector<EffectCandidate> EffectCatalogue(const sysid::SparseModel& model,
                                             const ModelResiduals& residuals,
                                             const EffectOptions& options);

/// Scores and ranks the catalogue. Throws std::invalid_argument for invalid options or a
/// `residuals` that is not of `model`.
EffectRanking RankEffects(const sysid::SparseModel& model, const ModelResiduals& residuals,
                          const EffectOptions& options = {});

/// The column of values of a candidate on the residual rows (a lagged control for kDelay, with
/// u[k − L] = u[0] at the first L samples of an episode). For a continuous model the column is
/// passed through the targets' differentiator (integrated along each episode by the trapezoid
/// rule, then differentiated with residuals.derivative), because the targets are the
/// differentiator's estimate of dx/dt: a term that jumps, such as sign(v), reaches them smoothed
/// over the stencil, and comparing the raw term with them would favour a smooth look-alike
/// (tanh(v/ε)) over the true law. Its coefficient is then that of the term in dx/dt itself.
Eigen::VectorXd CandidateColumn(const EffectCandidate& candidate, const ModelResiduals& residuals);

/// Whether an active term of the model earns its place: its equation refitted without it on the
/// training rows and scored on the held-out rows (the rows of RankEffects), and, by
/// validation::Diagnose, by simulation.
struct TermRemoval {
  std::string state;  // the equation
  int state_index = 0;
  std::string term;
  double coefficient = 0.0;  // its coefficient in the model
  /// Held-out RMS residual of the refitted equation with and without the term.
  double error_with = 0.0;
  double error_without = 0.0;
  /// criterion(without) − criterion(with) on the held-out rows: positive when the term earns
  /// its place (removing it raises the criterion), as EffectCandidate::criterion_change counts.
  double criterion_change = 0.0;
  /// Diagnose: the held-out k-step and free-run errors with (the model) and without the term
  /// (refitted), as in EffectCandidate; 0 not checked, +1 removing it does not make the k-step
  /// error worse, −1 it does (the free-run error is reported, not decisive: a spurious spring
  /// lowers it on a drifting position).
  int simulation_check = 0;
  int check_horizon = 0;
  double k_step_with = std::numeric_limits<double>::quiet_NaN();
  double k_step_without = std::numeric_limits<double>::quiet_NaN();
  double free_run_with = std::numeric_limits<double>::quiet_NaN();
  double free_run_without = std::numeric_limits<double>::quiet_NaN();
  /// Probably spurious: removing it raises the held-out criterion by less than
  /// EffectOptions::min_criterion_drop and (when checked) not the k-step error.
  bool spurious = false;
};

/// Every active term of every equation not in options.skip_states (an equation's only term is
/// left alone), with its held-out scores; `spurious` from the criterion alone.
std::vector<TermRemoval> RankTermRemovals(const sysid::SparseModel& model,
                                          const ModelResiduals& residuals,
                                          const EffectOptions& options);

/// The model with `removal`'s term dropped from its equation and the equation's other active
/// terms refitted by least squares on every row.
sysid::SparseModel ModelWithoutTerm(const sysid::SparseModel& model,
                                    const ModelResiduals& residuals, const TermRemoval& removal);

/// The held-out rows of RankEffects among `rows` regression rows: every 4th block of
/// max(2, min(block_length, rows/16)) rows (ascending).
std::vector<long> HeldOutRows(long rows, const EffectOptions& options);
/// The other rows of 0..rows-1 (the training rows), ascending; `test` ascending.
std::vector<long> TrainingRows(long rows, const std::vector<long>& test);

/// The model with the candidate's term (not a delay) added to its equation and that equation's
/// active terms and the new one refitted by least squares on every row (as ResidualAfter). Throws
/// std::invalid_argument for a delay candidate (not a library term).
sysid::SparseModel ModelWithCandidate(const sysid::SparseModel& model,
                                      const ModelResiduals& residuals,
                                      const EffectCandidate& candidate,
                                      const std::vector<char>* left_out = nullptr);
/// (`left_out`, one flag per row: rows the refit leaves out, e.g. those on the switching surface
/// of a sign() candidate, sysid::SwitchingRowMask, as a fit with it would.)

/// The residual of the candidate's equation after the least-squares refit of its active terms
/// plus the candidate on every row (N; the "after" curve of the report's plots).
Eigen::VectorXd ResidualAfter(const sysid::SparseModel& model, const ModelResiduals& residuals,
                              const EffectCandidate& candidate);

}  // namespace validation
