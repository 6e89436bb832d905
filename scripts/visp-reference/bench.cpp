// Time of ViSP 3.5's vpServo::computeControlLaw() for the 4-point tutorial task, CURRENT interaction
// (interaction matrix and its SVD pseudo-inverse recomputed on every call). Usage: bench [CALLS] [REPEATS].
// Prints the mean time per call of each repeat and the median over repeats, in microseconds; a second figure
// includes updating the 4 features (vpPoint::track + vpFeatureBuilder::create) before each call.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include <visp3/core/vpMath.h>
#include <visp3/core/vpPoint.h>
#include <visp3/visual_features/vpFeatureBuilder.h>
#include <visp3/visual_features/vpFeaturePoint.h>
#include <visp3/vs/vpServo.h>

int main(int argc, char **argv)
{
  const long calls = argc > 1 ? std::atol(argv[1]) : 200000;
  const int repeats = argc > 2 ? std::atoi(argv[2]) : 5;
  std::vector<vpPoint> pts = {vpPoint(-0.1, -0.1, 0), vpPoint(0.1, -0.1, 0), vpPoint(0.1, 0.1, 0),
                              vpPoint(-0.1, 0.1, 0)};
  const vpHomogeneousMatrix cdMo(0, 0, 0.75, 0, 0, 0);
  vpHomogeneousMatrix cMo(0.15, -0.1, 1., vpMath::rad(10), vpMath::rad(-10), vpMath::rad(50));
  vpServo task;
  task.setServo(vpServo::EYEINHAND_CAMERA);
  task.setInteractionMatrixType(vpServo::CURRENT);
  task.setLambda(0.5);
  vpFeaturePoint p[4], pd[4];
  for (unsigned i = 0; i < 4; i++) {
    pts[i].track(cdMo);
    vpFeatureBuilder::create(pd[i], pts[i]);
    pts[i].track(cMo);
    vpFeatureBuilder::create(p[i], pts[i]);
    task.addFeature(p[i], pd[i]);
  }
  double sink = 0;
  for (int mode = 0; mode < 2; mode++) {
    std::vector<double> us;
    for (int r = 0; r < repeats; r++) {
      const auto t0 = std::chrono::steady_clock::now();
      for (long k = 0; k < calls; k++) {
        if (mode == 1) {
          for (unsigned i = 0; i < 4; i++) {
            pts[i].track(cMo);
            vpFeatureBuilder::create(p[i], pts[i]);
          }
        }
        vpColVector v = task.computeControlLaw();
        sink += v[0];
      }
      const auto t1 = std::chrono::steady_clock::now();
      us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count() / calls);
      std::printf("%s repeat %d: %.4f us/call\n", mode ? "features+law" : "computeControlLaw", r, us.back());
    }
    std::sort(us.begin(), us.end());
    std::printf("%s median over %d repeats of %ld calls: %.4f us/call\n", mode ? "features+law" : "computeControlLaw",
                repeats, calls, us[us.size() / 2]);
  }
  std::fprintf(stderr, "(checksum %g)\n", sink);
  return 0;
}
