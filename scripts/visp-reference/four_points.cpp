// ViSP 3.5 reference traces, free camera (multipoint.md §3): vpServo EYEINHAND_CAMERA with vpFeaturePoint /
// vpFeatureBuilder on vpPoint, integrated by vpSimulatorCamera (wMc <- wMc * exp(dt v_sat), default saturation
// 1 m/s and 90 deg/s, whole-vector scaling). Optional target motion (pure translation in the world frame) and
// ideal compensation. Usage: four_points OUTDIR. Writes one CSV per case (see tests/data/visp/README.md).
#include <cmath>
#include <iostream>
#include <string>
#include <vector>

#include <visp3/core/vpMath.h>
#include <visp3/core/vpPoint.h>
#include <visp3/robot/vpSimulatorCamera.h>
#include <visp3/visual_features/vpFeatureBuilder.h>
#include <visp3/visual_features/vpFeaturePoint.h>
#include <visp3/vs/vpServo.h>

#include "common.h"

namespace
{
enum class MotionKind { Static, ConstantVelocity, Sinusoid };

/// Target translation in the world frame: d(t) = v t, or d(t) = a (.) (sin(w (.) t + phi) - sin(phi)).
struct Motion {
  MotionKind kind = MotionKind::Static;
  double v[3] = {0, 0, 0};
  double a[3] = {0, 0, 0};
  double w[3] = {0, 0, 0};
  double phi[3] = {0, 0, 0};

  void at(double t, double d[3], double dd[3]) const
  {
    for (int i = 0; i < 3; i++) {
      switch (kind) {
      case MotionKind::Static:
        d[i] = 0;
        dd[i] = 0;
        break;
      case MotionKind::ConstantVelocity:
        d[i] = v[i] * t;
        dd[i] = v[i];
        break;
      case MotionKind::Sinusoid:
        d[i] = a[i] * (std::sin(w[i] * t + phi[i]) - std::sin(phi[i]));
        dd[i] = a[i] * w[i] * std::cos(w[i] * t + phi[i]);
        break;
      }
    }
  }
};

struct Case {
  std::string name;
  std::vector<vpPoint> points; // target frame
  vpHomogeneousMatrix cMo0, cdMo;
  double lambda = 0.5;
  double dt = 0.04;
  int iters = 150;
  vpServo::vpServoIteractionMatrixType type = vpServo::CURRENT;
  Motion motion;
  bool compensate = false; // ideal: add cRw * d'(t_k) to the translational twist before saturation
};

std::vector<vpPoint> square4()
{
  return {vpPoint(-0.1, -0.1, 0), vpPoint(0.1, -0.1, 0), vpPoint(0.1, 0.1, 0), vpPoint(-0.1, 0.1, 0)};
}

std::vector<vpPoint> five_noncoplanar()
{
  std::vector<vpPoint> p = square4();
  p.push_back(vpPoint(0.03, 0.02, -0.12)); // 12 cm towards the camera at the desired pose
  return p;
}

vpHomogeneousMatrix pose(double tx, double ty, double tz, double rx_deg, double ry_deg, double rz_deg)
{
  // ViSP's 6-number constructor: translation + theta-u (rad)
  return vpHomogeneousMatrix(tx, ty, tz, vpMath::rad(rx_deg), vpMath::rad(ry_deg), vpMath::rad(rz_deg));
}

const char *type_name(vpServo::vpServoIteractionMatrixType t)
{
  switch (t) {
  case vpServo::CURRENT:
    return "current";
  case vpServo::DESIRED:
    return "desired";
  case vpServo::MEAN:
    return "mean";
  default:
    return "other";
  }
}

void run(const Case &c, const std::string &outdir)
{
  const unsigned n = static_cast<unsigned>(c.points.size());
  std::vector<vpPoint> pts = c.points;
  vpServo task;
  task.setServo(vpServo::EYEINHAND_CAMERA);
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

  vpSimulatorCamera robot;
  robot.setSamplingTime(c.dt);
  vpHomogeneousMatrix wMc = robot.getPosition();
  const vpHomogeneousMatrix wMo0 = wMc * c.cMo0;
  const bool moving = c.motion.kind != MotionKind::Static;

  std::vector<std::string> cols = {"iter", "t"};
  for (unsigned i = 0; i < n; i++) {
    cols.push_back("ex" + std::to_string(i));
    cols.push_back("ey" + std::to_string(i));
  }
  for (unsigned i = 0; i < n; i++) {
    cols.push_back("ex" + std::to_string(i) + "_px");
    cols.push_back("ey" + std::to_string(i) + "_px");
  }
  for (const char *s : {"err_norm", "err_norm_px", "vx", "vy", "vz", "wx", "wy", "wz", "sat_scale"})
    cols.push_back(s);
  push_pose_cols(cols, "cam");
  if (moving) {
    push_pose_cols(cols, "tgt");
    for (const char *s : {"vPx", "vPy", "vPz"})
      cols.push_back(s);
  }
  CsvWriter csv(outdir + "/" + c.name + ".csv", cols);
  const std::vector<double> vmax = {1.0, 1.0, 1.0, vpMath::rad(90), vpMath::rad(90), vpMath::rad(90)};

  double e0 = 0, elast = 0;
  for (int k = 0; k < c.iters; k++) {
    const double t = k * c.dt;
    wMc = robot.getPosition();
    double d[3], dd[3];
    c.motion.at(t, d, dd);
    vpHomogeneousMatrix wMo = vpHomogeneousMatrix(d[0], d[1], d[2], 0, 0, 0) * wMo0;
    vpHomogeneousMatrix cMo = wMc.inverse() * wMo;
    for (unsigned i = 0; i < n; i++) {
      pts[i].track(cMo);
      vpFeatureBuilder::create(p[i], pts[i]);
    }
    vpColVector v = task.computeControlLaw();
    vpColVector e = task.getError();
    vpColVector vw(3);
    for (int i = 0; i < 3; i++)
      vw[i] = dd[i];
    vpColVector vP = wMc.getRotationMatrix().inverse() * vw; // target velocity in the camera frame
    if (c.compensate)
      for (int i = 0; i < 3; i++)
        v[i] += vP[i];
    std::vector<double> vv(v.data, v.data + 6);
    const double scale = saturation_scale(vv, vmax);

    std::vector<double> r = {static_cast<double>(k), t};
    for (unsigned i = 0; i < 2 * n; i++)
      r.push_back(e[i]);
    for (unsigned i = 0; i < 2 * n; i++)
      r.push_back(800.0 * e[i]);
    const double en = e.frobeniusNorm();
    r.push_back(en);
    r.push_back(800.0 * en);
    for (int i = 0; i < 6; i++)
      r.push_back(v[i]);
    r.push_back(scale);
    push_pose(r, wMc);
    if (moving) {
      push_pose(r, wMo);
      for (int i = 0; i < 3; i++)
        r.push_back(vP[i]);
    }
    csv.row(r);
    if (k == 0)
      e0 = en;
    elast = en;
    robot.setVelocity(vpRobot::CAMERA_FRAME, v);
  }
  std::cerr << c.name << " (" << type_name(c.type) << "): row0 |e| = " << 800 * e0 << " px, final |e| = " << 800 * elast
            << " px\n";
}
/// Moving-target cases: current law (classical_true) and ideal compensation, 4 and 5 points.
void add_moving_cases(std::vector<Case> &cases, const vpHomogeneousMatrix &cMo_tut, const vpHomogeneousMatrix &cdMo_tut)
{
  Motion cv;
  cv.kind = MotionKind::ConstantVelocity;
  cv.v[0] = 0.05;
  cv.v[1] = -0.03;
  cv.v[2] = 0.02;
  Motion sn;
  sn.kind = MotionKind::Sinusoid;
  const double a[3] = {0.10, 0.05, 0.05}, w[3] = {1.0, 1.5, 0.7}, ph[3] = {0.0, M_PI / 2, 0.3};
  for (int i = 0; i < 3; i++) {
    sn.a[i] = a[i];
    sn.w[i] = w[i];
    sn.phi[i] = ph[i];
  }
  struct M {
    const char *tag;
    Motion m;
    bool five;
  };
  const M motions[] = {{"fp_cv", cv, false}, {"fp_sin", sn, false}, {"fp5_sin", sn, true}};
  for (const M &mm : motions)
    for (bool comp : {false, true}) {
      Case c;
      c.name = std::string(mm.tag) + (comp ? "_ideal" : "_classical_true");
      c.points = mm.five ? five_noncoplanar() : square4();
      c.cMo0 = cMo_tut;
      c.cdMo = cdMo_tut;
      c.iters = 125;
      c.motion = mm.m;
      c.compensate = comp;
      cases.push_back(c);
    }
  // Moving target with saturation active: sinusoid + large initial error + ideal compensation.
  {
    Case c;
    c.name = "fp_sin_sat_ideal";
    c.points = square4();
    c.cMo0 = pose(0.5, -0.4, 2.0, 20, -25, 70);
    c.cdMo = cdMo_tut;
    c.lambda = 1.5;
    c.iters = 125;
    c.motion = sn;
    c.compensate = true;
    cases.push_back(c);
  }
}
} // namespace

int main(int argc, char **argv)
{
  if (argc != 2) {
    std::cerr << "usage: four_points OUTDIR\n";
    return 2;
  }
  const std::string out = argv[1];
  const vpServo::vpServoIteractionMatrixType types[3] = {vpServo::CURRENT, vpServo::DESIRED, vpServo::MEAN};
  std::vector<Case> cases;
  const vpHomogeneousMatrix cdMo_tut = pose(0, 0, 0.75, 0, 0, 0);
  const vpHomogeneousMatrix cMo_tut = pose(0.15, -0.1, 1.0, 10, -10, 50);

  // Tutorial (reproduces traces_4pts/tut_*.csv; written to *_check.csv, compared by make-traces.sh)
  for (auto ty : types) {
    Case c;
    c.name = std::string("tut_") + type_name(ty) + "_check";
    c.points = square4();
    c.cMo0 = cMo_tut;
    c.cdMo = cdMo_tut;
    c.type = ty;
    cases.push_back(c);
  }
  // Three other initial poses x three interaction types.
  struct P {
    const char *tag;
    vpHomogeneousMatrix cMo, cdMo;
    double lambda;
    int iters;
  };
  const P poses[] = {
      {"poseA", pose(-0.1, 0.05, 1.2, -15, 20, -30), cdMo_tut, 0.5, 100},
      {"poseB", pose(0.05, 0.1, 0.6, 5, 15, 90), pose(0.02, -0.01, 0.5, 0, 0, 10), 0.8, 100},
      {"poseC", pose(-0.15, -0.1, 1.3, 20, -10, -70), cdMo_tut, 0.5, 100},
  };
  for (const P &ps : poses)
    for (auto ty : types) {
      Case c;
      c.name = std::string("fp_") + ps.tag + "_" + type_name(ty);
      c.points = square4();
      c.cMo0 = ps.cMo;
      c.cdMo = ps.cdMo;
      c.lambda = ps.lambda;
      c.iters = ps.iters;
      c.type = ty;
      cases.push_back(c);
    }
  // Saturated: large initial error and a high gain, the twist saturation is active for the first rows.
  for (auto ty : {vpServo::CURRENT, vpServo::MEAN}) {
    Case c;
    c.name = std::string("fp_sat_") + type_name(ty);
    c.points = square4();
    c.cMo0 = pose(0.5, -0.4, 2.0, 20, -25, 70);
    c.cdMo = cdMo_tut;
    c.lambda = 1.5;
    c.iters = 100;
    c.type = ty;
    cases.push_back(c);
  }
  // Five non-coplanar points, static target.
  for (auto ty : types) {
    Case c;
    c.name = std::string("fp5_") + type_name(ty);
    c.points = five_noncoplanar();
    c.cMo0 = cMo_tut;
    c.cdMo = cdMo_tut;
    c.type = ty;
    c.iters = 120;
    cases.push_back(c);
  }
  add_moving_cases(cases, cMo_tut, cdMo_tut);
  for (const Case &c : cases)
    run(c, out);
  return 0;
}
