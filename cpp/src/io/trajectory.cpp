#include "semnav/io/trajectory.hpp"

#include <fstream>
#include <iomanip>
#include <sstream>
#include <stdexcept>

#include "semnav/core/atomic_file.hpp"

namespace semnav {

void write_tum_trajectory(const std::string& path, const std::vector<StampedPose>& poses) {
    write_file_atomically(path, [&](std::ostream& out) {
        out << "# timestamp tx ty tz qx qy qz qw (camera to world, metres)\n";
        out << std::fixed;
        for (const StampedPose& p : poses) {
            const Eigen::Quaterniond q(p.T_w_c.linear());
            const Vec3 t = p.T_w_c.translation();
            out << std::setprecision(6) << p.timestamp << ' ' << std::setprecision(7) << t.x() << ' '
                << t.y() << ' ' << t.z() << ' ' << q.x() << ' ' << q.y() << ' ' << q.z() << ' ' << q.w()
                << '\n';
        }
    });
}

std::vector<StampedPose> read_tum_trajectory(const std::string& path) {
    std::ifstream in(path);
    if (!in) throw std::runtime_error(path + ": cannot open trajectory");
    std::vector<StampedPose> poses;
    std::string line;
    int number = 0;
    while (std::getline(in, line)) {
        ++number;
        if (line.empty() || line[0] == '#') continue;
        std::istringstream fields(line);
        double ts, tx, ty, tz, qx, qy, qz, qw;
        if (!(fields >> ts >> tx >> ty >> tz >> qx >> qy >> qz >> qw))
            throw std::runtime_error(path + ":" + std::to_string(number) + ": expected 8 numbers");
        Eigen::Quaterniond q(qw, qx, qy, qz);
        if (q.norm() < 1e-6) throw std::runtime_error(path + ":" + std::to_string(number) + ": zero quaternion");
        SE3 T = SE3::Identity();
        T.linear() = q.normalized().toRotationMatrix();
        T.translation() = Vec3(tx, ty, tz);
        poses.push_back({ts, T});
    }
    return poses;
}

}  // namespace semnav
