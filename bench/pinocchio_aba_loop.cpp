// Pinocchio's ABA in a C++ loop, for bench/bench_dynamics.py --cpp.
// model.txt: the joint count, then per joint "TYPE ax ay az R(9, row-major) p(3) mass c(3)
// Ixx Ixy Iyy Ixz Iyz Izz" (TYPE RX, RY, RZ or U for an unaligned revolute axis; inertia about
// the COM); states.bin: 64 x [q, v, tau] doubles. Prints the best-of-5 microseconds per call
// of argv[1] calls, a checksum and the accelerations at the first state.
#include <pinocchio/multibody.hpp>

#include <pinocchio/algorithm/aba.hpp>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>
#include <chrono>
using namespace pinocchio;
int main(int argc, char** argv) {
  std::ifstream in("model.txt");
  int n; in >> n;
  Model model;
  JointIndex parent = 0;
  for (int i = 0; i < n; i++) {
    std::string type; double ax[3], R[9], p[3], m, c[3], I[6];
    in >> type >> ax[0] >> ax[1] >> ax[2];
    for (double& v : R) in >> v;
    for (double& v : p) in >> v;
    in >> m >> c[0] >> c[1] >> c[2];
    for (double& v : I) in >> v;  // xx xy yy xz yz zz
    SE3::Matrix3 Rm; Rm << R[0], R[1], R[2], R[3], R[4], R[5], R[6], R[7], R[8];
    SE3 placement(Rm, SE3::Vector3(p[0], p[1], p[2]));
    std::string name = "j" + std::to_string(i);
    JointIndex id;
    if (type == "RX") id = model.addJoint(parent, JointModelRX(), placement, name);
    else if (type == "RY") id = model.addJoint(parent, JointModelRY(), placement, name);
    else if (type == "RZ") id = model.addJoint(parent, JointModelRZ(), placement, name);
    else id = model.addJoint(parent, JointModelRevoluteUnaligned(ax[0], ax[1], ax[2]), placement, name);
    Symmetric3 Is(I[0], I[1], I[2], I[3], I[4], I[5]);
    model.appendBodyToJoint(id, Inertia(m, Inertia::Vector3(c[0], c[1], c[2]), Is), SE3::Identity());
    parent = id;
  }
  Data data(model);
  const int S = 64; std::vector<double> buf(S * 3 * n);
  FILE* f = fopen("states.bin", "rb");
  if (fread(buf.data(), sizeof(double), buf.size(), f) != buf.size()) return 1;
  fclose(f);
  std::vector<Eigen::VectorXd> qs, vs, ts;
  for (int k = 0; k < S; k++) {
    qs.push_back(Eigen::Map<Eigen::VectorXd>(&buf[k * 3 * n], n));
    vs.push_back(Eigen::Map<Eigen::VectorXd>(&buf[k * 3 * n + n], n));
    ts.push_back(Eigen::Map<Eigen::VectorXd>(&buf[k * 3 * n + 2 * n], n));
  }
  long calls = std::stol(argv[1]);
  double best = 1e30, sum = 0;
  for (int rep = 0; rep < 5; rep++) {
    auto t0 = std::chrono::steady_clock::now();
    for (long k = 0; k < calls; k++) {
      int s = k % S;
      aba(model, data, qs[s], vs[s], ts[s]);
      sum += data.ddq[0];
    }
    auto t1 = std::chrono::steady_clock::now();
    double sec = std::chrono::duration<double>(t1 - t0).count();
    if (sec < best) best = sec;
  }
  // first state's result, to check against Python
  aba(model, data, qs[0], vs[0], ts[0]);
  printf("%.6f %g", 1e6 * best / calls, sum);
  for (int j = 0; j < n; j++) printf(" %.17g", data.ddq[j]);
  printf("\n");
  return 0;
}
