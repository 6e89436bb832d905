// ViSP 3.5 reference traces, Viper 850 (arm.md): vpViper850's kinematic model (get_fMc, get_eJe, get_cVe,
// getInverseKinematics) with the PTGREY FLEA2 camera mount of vpSimulatorViper850, vpServo EYEINHAND_L_cVe_eJe,
// and vpSimulatorViper850's articular update (setVelocity(ARTICULAR_FRAME) saturation + updateArticularPosition's
// Euler step and joint-limit "stop") re-run synchronously: the simulator class itself integrates in a thread
// on wall-clock waits, so it is not deterministic; every step below mirrors its code (see README.md).
// Usage: arm OUTDIR. Writes one CSV per case, arm_ik_checks.csv and arm_fk_jacobian.csv.
#include <cmath>
#include <cstdint>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include <visp3/core/vpMath.h>
#include <visp3/core/vpPoint.h>
#include <visp3/core/vpRxyzVector.h>
#include <visp3/core/vpVelocityTwistMatrix.h>
#include <visp3/robot/vpViper850.h>
#include <visp3/visual_features/vpFeatureBuilder.h>
#include <visp3/visual_features/vpFeaturePoint.h>
#include <visp3/vs/vpServo.h>

#include "common.h"

namespace
{
/// vpViper850 with settable software joint limits (used by getInverseKinematics) and the simulator's camera.
class Viper : public vpViper850
{
public:
  Viper(const vpColVector &qmin, const vpColVector &qmax)
  {
    joint_min = qmin;
    joint_max = qmax;
    // vpSimulatorViper850::init(TOOL_PTGREY_FLEA2_CAMERA, ...): eMc from these Rxyz angles and translation.
    vpRxyzVector erc_(vpMath::rad(0.1527764261), vpMath::rad(1.285092455), vpMath::rad(-90.75777848));
    vpTranslationVector etc_(-0.04558630174, -0.00134326752, 0.001000828017);
    init(vpViper850::TOOL_PTGREY_FLEA2_CAMERA, vpHomogeneousMatrix(etc_, vpRotationMatrix(erc_)));
  }
};

vpColVector deg6(double a, double b, double c, double d, double e, double f)
{
  vpColVector q(6);
  const double v[6] = {a, b, c, d, e, f};
  for (int i = 0; i < 6; i++)
    q[i] = vpMath::rad(v[i]);
  return q;
}

/// Tutorial limits (tutorial-ibvs-4pts-wireframe-robot-viper: the simulator's limits with its overrides).
vpColVector tut_qmin() { return deg6(-180, -135, -40, -190, -180, -184); }
vpColVector tut_qmax() { return deg6(180, 0, 270, 190, 180, 184); }
/// vpSimulatorViper850's rest configuration, the IK seed of initialiseCameraRelativeToObject.
vpColVector rest() { return deg6(0, -90, 180, 0, 90, 0); }

enum class LimitPolicy {
  Visp, // vpSimulatorViper850::updateArticularPosition as written (limit detected on the stored q_k)
  Spec  // arm.md §1 read literally (limit detected on the Euler step q_k + dt qd_k)
};

struct ArmCase {
  std::string name;
  vpHomogeneousMatrix fMo, cMo0, cdMo;
  double lambda = 0.5, dt = 0.04, qdot_max = 0.7;
  int iters = 150;
  vpServo::vpServoIteractionMatrixType type = vpServo::CURRENT;
  vpColVector qmin = tut_qmin(), qmax = tut_qmax();
  LimitPolicy policy = LimitPolicy::Visp;
};

/// vpSimulatorViper850::isInJointLimit on q: signed 1-based index of the joint furthest past a limit
/// (negative: min, positive: max; min checked first, ties keep the first found), 0 if none.
int in_joint_limit(const vpColVector &q, const vpColVector &qmin, const vpColVector &qmax)
{
  int art = 0;
  double diff = 0;
  for (unsigned i = 0; i < 6; i++)
    if (q[i] <= qmin[i] && qmin[i] - q[i] > diff) {
      diff = qmin[i] - q[i];
      art = -static_cast<int>(i) - 1;
    }
  for (unsigned i = 0; i < 6; i++)
    if (q[i] >= qmax[i] && q[i] - qmax[i] > diff) {
      diff = q[i] - qmax[i];
      art = static_cast<int>(i) + 1;
    }
  return art;
}

/// Result of one articular step.
struct JointStep {
  double scale;      // whole-vector speed factor of setVelocity
  vpColVector qd;    // joint velocity integrated (after scaling and the freeze)
  int state_in;      // limit state entering the step: 0, or +-joint (1-based; - min, + max)
  vpColVector q_next;
};

/// vpSimulatorViper850's setVelocity(ARTICULAR_FRAME) + updateArticularPosition, run synchronously.
class ArticularSim
{
public:
  explicit ArticularSim(const ArmCase &c) : c_(c) {}

  JointStep step(const vpColVector &q, const vpColVector &qdot)
  {
    JointStep s;
    // setVelocity(ARTICULAR_FRAME): whole-vector scaling, skipped while in the joint-limit state (ViSP's
    // "&& !jointLimit"); the literal spec reading always scales.
    s.scale = 1.0;
    if (c_.policy == LimitPolicy::Spec || !joint_limit_) {
      double m = 0;
      for (int j = 0; j < 6; j++)
        m = std::max(m, std::fabs(qdot[j]));
      if (m > c_.qdot_max)
        s.scale = c_.qdot_max / m;
    }
    s.qd = qdot * s.scale;
    s.state_in = joint_limit_ ? limit_sign_ * static_cast<int>(limit_art_) : 0;

    // updateArticularPosition
    if (joint_limit_) {
      const unsigned j = limit_art_ - 1;
      const double art = q[j] + c_.dt * s.qd[j];
      if (art <= c_.qmin[j] || art >= c_.qmax[j])
        s.qd = 0.0;
      else
        joint_limit_ = false;
    }
    s.q_next = q + c_.dt * s.qd;
    // ViSP's isInJointLimit reads the stored joints (q, before this step); the spec reading tests the step.
    const int jl = in_joint_limit(c_.policy == LimitPolicy::Visp ? q : s.q_next, c_.qmin, c_.qmax);
    if (jl != 0 && !joint_limit_) {
      const unsigned j = static_cast<unsigned>(std::abs(jl)) - 1;
      const double lim = jl < 0 ? c_.qmin[j] : c_.qmax[j];
      const double tau = (lim - s.q_next[j]) / s.qd[j];
      s.q_next += tau * s.qd;
      joint_limit_ = true;
      limit_art_ = j + 1;
      limit_sign_ = jl < 0 ? -1 : 1;
    }
    return s;
  }

private:
  const ArmCase &c_;
  bool joint_limit_ = false; // vpSimulatorViper850::jointLimit
  unsigned limit_art_ = 0;   // 1-based, jointLimitArt
  int limit_sign_ = 0;       // which side, for the log only
};

void run_arm(const ArmCase &c, const std::string &outdir)
{
  Viper robot(c.qmin, c.qmax);
  std::vector<vpPoint> pts = {vpPoint(-0.1, -0.1, 0), vpPoint(0.1, -0.1, 0), vpPoint(0.1, 0.1, 0),
                              vpPoint(-0.1, 0.1, 0)};
  const unsigned n = 4;
  vpServo task;
  task.setServo(vpServo::EYEINHAND_L_cVe_eJe);
  task.setInteractionMatrixType(c.type);
  task.setLambda(c.lambda);
  std::vector<vpFeaturePoint> p(n), pd(n);
  for (unsigned i = 0; i < n; i++) {
    pts[i].track(c.cdMo);
    vpFeatureBuilder::create(pd[i], pts[i]);
    pts[i].track(c.cMo0);
    vpFeatureBuilder::create(p[i], pts[i]);
  }
  for (unsigned i = 0; i < n; i++)
    task.addFeature(p[i], pd[i]);
  vpVelocityTwistMatrix cVe;
  robot.get_cVe(cVe);
  task.set_cVe(cVe);

  // initialiseCameraRelativeToObject: IK of fMc = fMo cMo^-1 seeded at the rest configuration.
  vpColVector q = rest();
  const unsigned nsol = robot.getInverseKinematics(c.fMo * c.cMo0.inverse(), q);
  if (nsol == 0)
    throw std::runtime_error(c.name + ": initial pose unreachable");
  const vpHomogeneousMatrix fMc0 = robot.get_fMc(q);

  std::vector<std::string> cols = {"iter", "t"};
  for (int j = 1; j <= 6; j++)
    cols.push_back("q" + std::to_string(j));
  for (int j = 1; j <= 6; j++)
    cols.push_back("qdot" + std::to_string(j));
  for (unsigned i = 0; i < n; i++) {
    cols.push_back("ex" + std::to_string(i));
    cols.push_back("ey" + std::to_string(i));
  }
  cols.push_back("err_norm");
  cols.push_back("err_norm_px");
  push_pose_cols(cols, "cam");
  push_pose_cols(cols, "c0");
  for (const char *s : {"vcx", "vcy", "vcz", "wcx", "wcy", "wcz", "sat_scale", "limit_state"})
    cols.push_back(s);
  for (int j = 1; j <= 6; j++)
    cols.push_back("qdot_applied" + std::to_string(j));
  CsvWriter csv(outdir + "/" + c.name + ".csv", cols);

  ArticularSim sim(c);
  int limit_rows = 0;
  double e0 = 0, elast = 0;
  for (int k = 0; k < c.iters; k++) {
    const vpHomogeneousMatrix fMc = robot.get_fMc(q);
    const vpHomogeneousMatrix cMo = fMc.inverse() * c.fMo;
    for (unsigned i = 0; i < n; i++) {
      pts[i].track(cMo);
      vpFeatureBuilder::create(p[i], pts[i]);
    }
    vpMatrix eJe;
    robot.get_eJe(q, eJe);
    task.set_eJe(eJe);
    const vpColVector qdot = task.computeControlLaw();
    const vpColVector e = task.getError();
    const vpColVector vc = vpMatrix(cVe) * eJe * qdot;

    const JointStep st = sim.step(q, qdot);
    const double scale = st.scale;
    const vpColVector &qd = st.qd;
    const int logged_state = st.state_in;
    const vpColVector qn = st.q_next;

    std::vector<double> r = {static_cast<double>(k), k * c.dt};
    for (int j = 0; j < 6; j++)
      r.push_back(q[j]);
    for (int j = 0; j < 6; j++)
      r.push_back(qdot[j]);
    for (unsigned i = 0; i < 2 * n; i++)
      r.push_back(e[i]);
    const double en = e.frobeniusNorm();
    r.push_back(en);
    r.push_back(800.0 * en);
    push_pose(r, fMc);
    push_pose(r, fMc0.inverse() * fMc);
    for (int j = 0; j < 6; j++)
      r.push_back(vc[j]);
    r.push_back(scale);
    r.push_back(logged_state);
    for (int j = 0; j < 6; j++)
      r.push_back(qd[j]);
    csv.row(r);
    if (logged_state != 0)
      limit_rows++;
    if (k == 0)
      e0 = en;
    elast = en;
    q = qn;
  }
  std::cerr << c.name << ": IK solutions " << nsol << ", row0 |e| = " << 800 * e0 << " px, final |e| = " << 800 * elast
            << " px, rows in limit state " << limit_rows << "\n";
}

/// Deterministic uniform in [0, 1) from a 64-bit Mersenne twister (portable, unlike std distributions).
double uniform01(std::mt19937_64 &g) { return static_cast<double>(g() >> 11) * (1.0 / 9007199254740992.0); }

vpColVector random_q(std::mt19937_64 &g, const vpColVector &qmin, const vpColVector &qmax, double margin)
{
  vpColVector q(6);
  for (unsigned j = 0; j < 6; j++)
    q[j] = qmin[j] + margin + (qmax[j] - qmin[j] - 2 * margin) * uniform01(g);
  return q;
}

void push_matrix(std::vector<double> &r, const vpMatrix &M)
{
  for (unsigned i = 0; i < M.getRows(); i++)
    for (unsigned j = 0; j < M.getCols(); j++)
      r.push_back(M[i][j]);
}

void push_homogeneous(std::vector<double> &r, const vpHomogeneousMatrix &M)
{
  for (unsigned i = 0; i < 3; i++)
    for (unsigned j = 0; j < 4; j++)
      r.push_back(M[i][j]);
}

void push_matrix_cols(std::vector<std::string> &c, const std::string &name, unsigned rows, unsigned cols)
{
  for (unsigned i = 0; i < rows; i++)
    for (unsigned j = 0; j < cols; j++)
      c.push_back(name + "_" + std::to_string(i) + std::to_string(j));
}

/// Every valid IK solution ViSP returns for fMc: getInverseKinematics returns only the one nearest its seed,
/// so it is called from a grid of seeds (and from each solution found) and the distinct answers are kept.
std::vector<vpColVector> all_ik(const Viper &robot, const vpHomogeneousMatrix &fMc, unsigned &nbsol)
{
  std::vector<vpColVector> sols;
  auto add = [&](vpColVector seed) {
    nbsol = robot.getInverseKinematics(fMc, seed);
    if (nbsol == 0)
      return;
    for (const vpColVector &s : sols)
      if ((s - seed).frobeniusNorm() < 1e-9)
        return;
    sols.push_back(seed);
  };
  const double q1s[] = {-M_PI, -2 * M_PI / 3, -M_PI / 3, 0, M_PI / 3, 2 * M_PI / 3, M_PI};
  const double q2s[] = {-2.2, -1.5, -0.8, -0.1};
  const double q3s[] = {-0.5, 0.5, 1.5, 2.5, 3.5, 4.5};
  const double q4s[] = {-3.0, -1.5, 0.0, 1.5, 3.0};
  const double q5s[] = {-2.5, -1.0, 1.0, 2.5};
  const double q6s[] = {-2.0, 0.0, 2.0};
  for (double a : q1s)
    for (double b : q2s)
      for (double c : q3s)
        for (double d : q4s)
          for (double e : q5s)
            for (double f : q6s) {
              vpColVector s(6);
              s[0] = a, s[1] = b, s[2] = c, s[3] = d, s[4] = e, s[5] = f;
              add(s);
            }
  return sols;
}

void ik_checks(const std::string &outdir)
{
  Viper robot(tut_qmin(), tut_qmax());
  std::vector<vpHomogeneousMatrix> poses;
  const vpHomogeneousMatrix fMo_tut(vpTranslationVector(0.40, 0, -0.15),
                                    vpRotationMatrix(vpRxyzVector(-M_PI, 0, M_PI / 2.)));
  poses.push_back(fMo_tut * vpHomogeneousMatrix(0.15, -0.1, 1., vpMath::rad(10), vpMath::rad(-10), vpMath::rad(50))
                                .inverse());
  std::mt19937_64 g(20261215);
  while (poses.size() < 12)
    poses.push_back(robot.get_fMc(random_q(g, tut_qmin(), tut_qmax(), 0.2)));

  std::vector<std::string> cols = {"pose", "nbsol", "found", "sol", "is_nearest"};
  push_pose_cols(cols, "fMc");
  push_matrix_cols(cols, "fMc", 3, 4);
  for (int j = 1; j <= 6; j++)
    cols.push_back("q" + std::to_string(j));
  cols.push_back("fk_residual");
  cols.push_back("rest_distance");
  CsvWriter csv(outdir + "/arm_ik_checks.csv", cols);
  const double w[6] = {8, 4, 4, 1, 1, 1};
  for (size_t pi = 0; pi < poses.size(); pi++) {
    unsigned nbsol = 0;
    std::vector<vpColVector> sols = all_ik(robot, poses[pi], nbsol);
    vpColVector nearest = rest();
    robot.getInverseKinematics(poses[pi], nearest);
    for (size_t si = 0; si < sols.size(); si++) {
      const vpColVector &q = sols[si];
      const vpHomogeneousMatrix M = robot.get_fMc(q);
      double res = 0;
      for (unsigned i = 0; i < 3; i++)
        for (unsigned j = 0; j < 4; j++)
          res = std::max(res, std::fabs(M[i][j] - poses[pi][i][j]));
      // ViSP's weighted distance to the seed, each difference wrapped to the nearer of d, d -/+ 2 pi.
      double dist = 0;
      const vpColVector r0 = rest();
      for (unsigned j = 0; j < 6; j++) {
        double d = r0[j] - q[j];
        if (d > 0 && std::fabs(d - 2 * M_PI) < std::fabs(d))
          d -= 2 * M_PI;
        else if (d <= 0 && std::fabs(d + 2 * M_PI) < std::fabs(d))
          d += 2 * M_PI;
        dist += w[j] * d * d;
      }
      std::vector<double> r = {static_cast<double>(pi), static_cast<double>(nbsol), static_cast<double>(sols.size()),
                               static_cast<double>(si), (q - nearest).frobeniusNorm() < 1e-12 ? 1.0 : 0.0};
      push_pose(r, poses[pi]);
      push_homogeneous(r, poses[pi]);
      for (unsigned j = 0; j < 6; j++)
        r.push_back(q[j]);
      r.push_back(res);
      r.push_back(dist);
      csv.row(r);
    }
    std::cerr << "IK pose " << pi << ": ViSP nbsol " << nbsol << ", distinct found " << sols.size() << "\n";
  }
}

void fk_jacobian(const std::string &outdir)
{
  Viper robot(tut_qmin(), tut_qmax());
  std::vector<std::string> cols;
  for (int j = 1; j <= 6; j++)
    cols.push_back("q" + std::to_string(j));
  push_matrix_cols(cols, "fMe", 3, 4);
  push_matrix_cols(cols, "fMc", 3, 4);
  push_matrix_cols(cols, "eJe", 6, 6);
  push_matrix_cols(cols, "fJe", 6, 6);
  CsvWriter csv(outdir + "/arm_fk_jacobian.csv", cols);
  std::mt19937_64 g(42);
  std::vector<vpColVector> qs = {rest(), deg6(41.068877, -83.908197, 135.719845, -9.508247, 138.560274, -15.022597)};
  while (qs.size() < 12)
    qs.push_back(random_q(g, tut_qmin(), tut_qmax(), 0.0));
  for (const vpColVector &q : qs) {
    std::vector<double> r;
    for (unsigned j = 0; j < 6; j++)
      r.push_back(q[j]);
    vpHomogeneousMatrix fMe;
    robot.get_fMe(q, fMe);
    push_homogeneous(r, fMe);
    push_homogeneous(r, robot.get_fMc(q));
    vpMatrix eJe, fJe;
    robot.get_eJe(q, eJe);
    robot.get_fJe(q, fJe);
    push_matrix(r, eJe);
    push_matrix(r, fJe);
    csv.row(r);
  }
  vpHomogeneousMatrix eMc;
  robot.get_eMc(eMc);
  std::cerr << "eMc translation " << eMc.getTranslationVector().t() << " theta-u "
            << vpThetaUVector(eMc.getRotationMatrix()).t() << "\n";
}
} // namespace

int main(int argc, char **argv)
{
  if (argc != 2) {
    std::cerr << "usage: arm OUTDIR\n";
    return 2;
  }
  const std::string out = argv[1];
  ArmCase tut;
  tut.fMo = vpHomogeneousMatrix(vpTranslationVector(0.40, 0, -0.15), vpRotationMatrix(vpRxyzVector(-M_PI, 0, M_PI / 2.)));
  tut.cMo0 = vpHomogeneousMatrix(0.15, -0.1, 1., vpMath::rad(10), vpMath::rad(-10), vpMath::rad(50));
  tut.cdMo = vpHomogeneousMatrix(0, 0, 0.75, 0, 0, 0);
  std::vector<ArmCase> cases;
  {
    ArmCase c = tut;
    c.name = "arm_tut_current_check";
    cases.push_back(c);
  }
  {
    ArmCase c = tut;
    c.name = "arm_tut_dt002_n300";
    c.dt = 0.02;
    c.iters = 300;
    cases.push_back(c);
  }
  {
    ArmCase c = tut;
    c.name = "arm_tut_dt005_n120";
    c.dt = 0.05;
    c.iters = 120;
    cases.push_back(c);
  }
  for (auto ty : {vpServo::CURRENT, vpServo::MEAN}) {
    ArmCase c = tut;
    c.name = ty == vpServo::CURRENT ? "arm_pose2_current" : "arm_pose2_mean";
    c.fMo = vpHomogeneousMatrix(vpTranslationVector(0.55, 0.20, -0.05),
                                vpRotationMatrix(vpRxyzVector(-M_PI, 0.15, M_PI / 3.)));
    c.cMo0 = vpHomogeneousMatrix(-0.10, 0.08, 0.9, vpMath::rad(-12), vpMath::rad(8), vpMath::rad(-35));
    c.cdMo = vpHomogeneousMatrix(0.02, 0, 0.6, 0, 0, vpMath::rad(5));
    c.type = ty;
    c.iters = 100;
    cases.push_back(c);
  }
  {
    ArmCase c = tut;
    c.name = "arm_sat_current";
    c.lambda = 1.5;
    c.iters = 100;
    cases.push_back(c);
  }
  for (LimitPolicy pol : {LimitPolicy::Visp, LimitPolicy::Spec}) {
    ArmCase c = tut;
    c.name = pol == LimitPolicy::Visp ? "arm_limit_q1min_visp" : "arm_limit_q1min_spec";
    c.qmin[0] = vpMath::rad(20.0); // q1 goes from 41.07 deg down to 3.21 deg in the free run
    c.policy = pol;
    c.iters = 100;
    cases.push_back(c);
  }
  for (LimitPolicy pol : {LimitPolicy::Visp, LimitPolicy::Spec}) {
    ArmCase c = tut;
    c.name = pol == LimitPolicy::Visp ? "arm_limit_q3max_visp" : "arm_limit_q3max_spec";
    c.qmax[2] = vpMath::rad(170.0); // q3 goes from 130.12 deg up to 195.18 deg in the free run
    c.policy = pol;
    c.iters = 100;
    cases.push_back(c);
  }
  for (const ArmCase &c : cases)
    run_arm(c, out);
  ik_checks(out);
  fk_jacobian(out);
  return 0;
}
