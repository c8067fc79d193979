// Fit dx/dt = Θ(x)Ξ from a CSV file, print the equations, then simulate the model from the first
// sample (SparseModel::Simulate: explicit Runge–Kutta, or CVODE BDF for a stiff model) and report
// the integrator it used and the free-run error against the data.
//
//   fit_csv_and_simulate DATA.csv x,y,z [THRESHOLD]
//
// DATA.csv has a time column `t` and one column per state (e.g. from
// `sindy simulate docs/examples/lorenz_true.json --x0 -8,8,27 --t-end 10 --dt 0.002 -o lorenz.csv`).
#include <cmath>
#include <cstdio>
#include <exception>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include <sysid/sysid.hpp>

int main(int argc, char** argv) {
  if (argc < 3) {
    std::cerr << "usage: " << argv[0] << " DATA.csv STATE[,STATE...] [THRESHOLD]\n";
    return 2;
  }
  try {
    sysid::TrajectoryColumns columns;
    std::stringstream names(argv[2]);
    for (std::string name; std::getline(names, name, ',');) columns.state.push_back(name);
    const sysid::Trajectory data = sysid::MakeTrajectory(sysid::ReadCsv(argv[1]), columns);

    // The pipeline of `sindy fit`: degree-2 polynomials, fourth-order central differences,
    // STLSQ; the model carries its provenance and fit metrics, as `sindy fit -o` writes them.
    sysid::FitPipelineOptions options;
    options.libraries = {"poly:2"};
    options.fit.derivative = sysid::ParseDerivativeSpec("fd4");
    options.fit.stlsq.threshold = argc > 3 ? std::stod(argv[3]) : 0.1;
    sysid::Provenance provenance;
    provenance.data = argv[1];
    const sysid::FitPipelineResult fit = sysid::RunFitPipeline(data, options, provenance);
    std::cout << fit.model.Equations() << '\n';

    // Free run of the first episode with the default integrator, chosen for this model (the
    // stiffness test uses the model's exact Jacobian, as CVODE's BDF would).
    const sysid::Episode& episode = data.episodes.front();
    const Eigen::VectorXd x0 = episode.x.row(0).transpose();
    const integrators::SimulationResult run =
        fit.model.Simulate(x0, episode.t, Eigen::MatrixXd(episode.num_samples(), 0));
    if (!run.ok()) {
      std::cerr << "simulation stopped at t = " << run.time_reached << ": " << run.message << '\n';
      return 1;
    }
    const long k = run.states.rows();
    const double rmse =
        std::sqrt((run.states - episode.x.topRows(k)).squaredNorm() / (k * episode.x.cols()));
    std::printf("free run over %ld samples: RMSE %.3g (state units); integrator %s (%s)\n", k, rmse,
                run.method.c_str(), run.method_reason.c_str());
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << '\n';
    return 2;
  }
  return 0;
}
