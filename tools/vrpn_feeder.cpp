// A VRPN tracker server fed from stdin, for real-protocol mocap tests.
//
// Usage: vrpn_feeder PORT
// Reads lines "NAME x y z qx qy qz qw" (metres, unit quaternion, scalar last) from stdin and
// publishes each as sensor 0 of the vrpn_Tracker_Server NAME on 127.0.0.1:PORT, the way a Vicon
// or OptiTrack VRPN bridge does. A line "quit" (or end of input) stops it.
#include <vrpn_Connection.h>
#include <vrpn_Tracker.h>

#include <sys/select.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <memory>
#include <sstream>
#include <string>

int main(int argc, char** argv) {
  const int port = argc > 1 ? std::atoi(argv[1]) : 3883;
  vrpn_Connection* connection = vrpn_create_server_connection(port);
  if (connection == nullptr || !connection->doing_okay()) {
    std::fprintf(stderr, "vrpn_feeder: cannot listen on port %d\n", port);
    return 1;
  }
  std::map<std::string, std::unique_ptr<vrpn_Tracker_Server>> trackers;
  std::string pending;
  char buffer[4096];
  std::printf("ready %d\n", port);
  std::fflush(stdout);
  for (;;) {
    fd_set fds;
    FD_ZERO(&fds);
    FD_SET(0, &fds);
    timeval timeout{0, 1000};  // 1 ms: keep serving the connection between lines
    if (select(1, &fds, nullptr, nullptr, &timeout) > 0) {
      const ssize_t n = read(0, buffer, sizeof(buffer));
      if (n <= 0) break;
      pending.append(buffer, static_cast<size_t>(n));
      size_t eol;
      while ((eol = pending.find('\n')) != std::string::npos) {
        std::istringstream line(pending.substr(0, eol));
        pending.erase(0, eol + 1);
        std::string name;
        vrpn_float64 pos[3], quat[4];
        if (!(line >> name)) continue;
        if (name == "quit") return 0;
        if (!(line >> pos[0] >> pos[1] >> pos[2] >> quat[0] >> quat[1] >> quat[2] >> quat[3])) continue;
        auto& tracker = trackers[name];
        if (!tracker) tracker.reset(new vrpn_Tracker_Server(name.c_str(), connection, 1));
        timeval now;
        vrpn_gettimeofday(&now, nullptr);
        tracker->report_pose(0, now, pos, quat);
      }
    }
    for (auto& t : trackers) t.second->mainloop();
    connection->mainloop();
  }
  return 0;
}
