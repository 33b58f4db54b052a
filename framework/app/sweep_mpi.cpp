// The sweep under mpirun / srun (issue #17): rank 0 hands cases out one at a
// time as ranks ask for them (cases differ wildly in cost, so no static
// split), every rank (rank 0 included) runs its cases as child processes with
// the same executor as the serial sweep, and rank 0 writes the same table and
// picture. Case folders must be on a filesystem that every rank sees (rank 0
// reads the summaries; a restart reads them to skip finished cases).
//
// Why child processes and not the run in-process: a case that crashes
// (segfault, abort in a plugin, out of memory, a CUDA error) takes down its
// process; in-process it would take down the rank, and MPI aborts the whole
// job when a rank dies. A child also starts with fresh global state (the
// interrupt flag, OpenMP pool, CUDA context, the non-thread-safe HDF5
// library), gets its own CUDA_VISIBLE_DEVICES and OMP_NUM_THREADS, writes its
// own run.log, and is stopped and resumed exactly as in the serial sweep. The
// price, a fork+exec per case (milliseconds), is nothing beside a case.
//
// Protocol (all messages small, on MPI_COMM_WORLD):
//   worker -> 0  kReq     (no data)            "I have a free slot"
//   0 -> worker  kCase    int case (-1: none)  the answer to every kReq
//   worker -> 0  kResult  "index\nstatus\nerror"
//   worker -> 0  kDone    (no data)            no case running, no request pending, no more to come
//   0 -> worker  kStop    int signal           stop: forward it to the running cases
//   0 -> worker  kExit    (no data)            last message rank 0 sends a worker
// Everything is polled (MPI_Iprobe, waitpid WNOHANG, 20 ms sleeps): a rank
// also watches its own children and signals, and a blocking MPI call would
// spin a core that the cases need.
#ifdef PERITHERM_HAVE_MPI
#define OMPI_SKIP_MPICXX 1
#define MPICH_SKIP_MPICXX 1
#include <mpi.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <sstream>

#include "app/sweep.hpp"

namespace peritherm::sweep {
namespace {

enum Tag { kReq = 1, kCase, kResult, kDone, kStop, kExit };

bool env_set(const char* k) {
  const char* v = std::getenv(k);
  return v && *v;
}

// GPUs this process may use: CUDA_VISIBLE_DEVICES if set, else the driver's list.
std::vector<std::string> visible_gpus() {
  std::vector<std::string> g;
  if (const char* v = std::getenv("CUDA_VISIBLE_DEVICES")) {
    std::stringstream ss(v);
    for (std::string d; std::getline(ss, d, ',');)
      if (!d.empty()) g.push_back(d);
    return g;
  }
  std::error_code ec;
  std::size_t n = 0;
  for (auto it = fs::directory_iterator("/proc/driver/nvidia/gpus", ec); !ec && it != fs::directory_iterator();
       it.increment(ec))
    ++n;
  for (std::size_t i = 0; i < n; ++i) g.push_back(std::to_string(i));
  return g;
}

std::string recv_string(int src, int tag, MPI_Status* st = nullptr) {
  MPI_Status s;
  MPI_Probe(src, tag, MPI_COMM_WORLD, &s);
  int n = 0;
  MPI_Get_count(&s, MPI_CHAR, &n);
  std::string b(static_cast<std::size_t>(n), '\0');
  MPI_Recv(b.data(), n, MPI_CHAR, s.MPI_SOURCE, tag, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
  if (st) *st = s;
  return b;
}

void send_result(std::size_t i, const Outcome& o) {
  const std::string m = std::to_string(i) + "\n" + o.status + "\n" + o.error;
  MPI_Send(m.data(), static_cast<int>(m.size()), MPI_CHAR, 0, kResult, MPI_COMM_WORLD);
}

// Per rank: GPU by local rank (round robin when ranks outnumber GPUs), OpenMP
// threads = the node's cores shared among its ranks' slots. Rank 0 prints the table.
void place(Executor& ex, const Plan& plan, int rank, int size) {
  MPI_Comm node;
  MPI_Comm_split_type(MPI_COMM_WORLD, MPI_COMM_TYPE_SHARED, rank, MPI_INFO_NULL, &node);
  int lrank = 0, lsize = 1;
  MPI_Comm_rank(node, &lrank);
  MPI_Comm_size(node, &lsize);
  MPI_Comm_free(&node);
  char host[256] = {0};
  gethostname(host, sizeof host - 1);
  std::string line = "rank " + std::to_string(rank) + " on " + host + " (local rank " + std::to_string(lrank) + " of " +
                     std::to_string(lsize) + "): ";
  const auto gpus = visible_gpus();
#ifdef PERITHERM_CUDA_BUILD
  if (!gpus.empty()) {
    const std::string dev = gpus[static_cast<std::size_t>(lrank) % gpus.size()];
    ex.set_env("CUDA_VISIBLE_DEVICES", dev);
    const int sharing = (lsize - 1 - lrank % static_cast<int>(gpus.size())) / static_cast<int>(gpus.size()) + 1;
    line += "GPU " + dev + " of " + std::to_string(gpus.size()) +
            (lsize > static_cast<int>(gpus.size()) ? " (shared round-robin by " + std::to_string(sharing) + " ranks)"
                                                   : "");
  } else {
    line += "no GPU visible (execution.backend: cuda cases will fail)";
  }
#else
  line += std::to_string(gpus.size()) + " GPU(s) visible, but this build has no CUDA backend: cases run on the CPU";
#endif
  if (const std::string t = ex.share_cores(static_cast<unsigned>(lsize * plan.jobs)); !t.empty()) line += "; " + t;
  if (rank == 0) {
    std::fprintf(stderr, "[sweep] MPI: %d ranks, %d case(s) at a time per rank\n[sweep]   %s\n", size, plan.jobs,
                 line.c_str());
    for (int r = 1; r < size; ++r) std::fprintf(stderr, "[sweep]   %s\n", recv_string(r, kResult).c_str());
  } else {
    MPI_Send(line.data(), static_cast<int>(line.size()), MPI_CHAR, 0, kResult, MPI_COMM_WORLD);
  }
}

int coordinator(Plan& plan, Executor& ex, int size) {
  std::vector<std::optional<Outcome>> outcome(plan.cases.size());
  std::size_t skipped = 0, ran = 0;
  auto queue = plan.todo(skipped);
  std::fprintf(stderr, "[sweep] %zu cases, %zu to run, %zu already completed or failed\n", plan.cases.size(),
               queue.size(), skipped);
  std::size_t next = 0;
  std::vector<bool> done(static_cast<std::size_t>(size), false);
  int ndone = 0, seen = 0;
  bool stopping = false;
  auto record = [&](std::size_t i, const Outcome& o) {
    if (i < outcome.size()) outcome[i] = o;
  };
  while (true) {
    if (g_signal_count != seen) {
      seen = g_signal_count;
      const int sig = seen > 1 ? SIGKILL : static_cast<int>(g_signal);
      std::fprintf(stderr, "[sweep] %s: %s every rank's cases, starting no more\n", strsignal(g_signal),
                   sig == SIGKILL ? "killing" : "stopping");
      stopping = true;
      ex.forward(sig);
      for (int r = 1; r < size; ++r)
        if (!done[static_cast<std::size_t>(r)]) MPI_Send(&sig, 1, MPI_INT, r, kStop, MPI_COMM_WORLD);
      plan.write_table(outcome, false);  // in case the launcher kills us before the cases end
    }
    int flag = 0;
    MPI_Status st;
    while (MPI_Iprobe(MPI_ANY_SOURCE, MPI_ANY_TAG, MPI_COMM_WORLD, &flag, &st) == MPI_SUCCESS && flag) {
      const int src = st.MPI_SOURCE;
      if (st.MPI_TAG == kReq) {
        MPI_Recv(nullptr, 0, MPI_CHAR, src, kReq, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
        int c = (stopping || next >= queue.size()) ? -1 : static_cast<int>(queue[next++]);
        if (c >= 0) ++ran;
        MPI_Send(&c, 1, MPI_INT, src, kCase, MPI_COMM_WORLD);
      } else if (st.MPI_TAG == kResult) {
        std::stringstream ss(recv_string(src, kResult));
        std::string idx, status, error;
        std::getline(ss, idx);
        std::getline(ss, status);
        std::getline(ss, error, '\0');
        record(std::stoul(idx), {status, error});
        if (status == "running_elsewhere" || status == "not_run") --ran;
      } else if (st.MPI_TAG == kDone) {
        MPI_Recv(nullptr, 0, MPI_CHAR, src, kDone, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
        done[static_cast<std::size_t>(src)] = true;
        ++ndone;
      } else {  // not expected: drop it
        recv_string(src, st.MPI_TAG);
      }
    }
    while (!stopping && next < queue.size() && static_cast<int>(ex.running()) < plan.jobs) {
      const std::size_t i = queue[next++];
      if (auto o = ex.start(i)) record(i, *o);
      else ++ran;
    }
    for (auto& [i, o] : ex.reap()) record(i, o);
    if (ndone == size - 1 && ex.running() == 0 && (stopping || next >= queue.size())) break;
    sleep_ms(20);
  }
  for (int r = 1; r < size; ++r) MPI_Send(nullptr, 0, MPI_CHAR, r, kExit, MPI_COMM_WORLD);
  return plan.finish(outcome, ran, skipped, stopping);
}

void worker(Plan& plan, Executor& ex) {
  bool pending = false, no_more = false, done_sent = false;
  int seen = 0;
  while (true) {
    if (g_signal_count != seen) {  // the launcher signalled this rank directly
      seen = g_signal_count;
      ex.forward(seen > 1 ? SIGKILL : static_cast<int>(g_signal));
      no_more = true;
    }
    int flag = 0;
    MPI_Status st;
    bool exit_now = false;
    while (MPI_Iprobe(0, MPI_ANY_TAG, MPI_COMM_WORLD, &flag, &st) == MPI_SUCCESS && flag) {
      if (st.MPI_TAG == kCase) {
        int c = -1;
        MPI_Recv(&c, 1, MPI_INT, 0, kCase, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
        pending = false;
        if (c < 0) {
          no_more = true;
        } else if (no_more || ex.stopping()) {
          send_result(static_cast<std::size_t>(c), {"not_run", ""});
        } else if (auto o = ex.start(static_cast<std::size_t>(c))) {
          send_result(static_cast<std::size_t>(c), *o);
        }
      } else if (st.MPI_TAG == kStop) {
        int sig = SIGTERM;
        MPI_Recv(&sig, 1, MPI_INT, 0, kStop, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
        if (sig == SIGKILL || !ex.stopping()) ex.forward(sig);
        no_more = true;
      } else if (st.MPI_TAG == kExit) {
        MPI_Recv(nullptr, 0, MPI_CHAR, 0, kExit, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
        exit_now = true;
        break;
      } else {
        recv_string(0, st.MPI_TAG);
      }
    }
    if (exit_now) return;
    for (auto& [i, o] : ex.reap()) send_result(i, o);
    if (!done_sent) {
      if (!no_more && !pending && static_cast<int>(ex.running()) < plan.jobs) {
        MPI_Send(nullptr, 0, MPI_CHAR, 0, kReq, MPI_COMM_WORLD);
        pending = true;
      }
      if (no_more && !pending && ex.running() == 0) {
        MPI_Send(nullptr, 0, MPI_CHAR, 0, kDone, MPI_COMM_WORLD);
        done_sent = true;
      }
    }
    sleep_ms(20);
  }
}

}  // namespace

bool launched_under_mpi() {
  if (const char* f = std::getenv("PERITHERM_MPI")) return std::strcmp(f, "0") != 0;
  for (const char* k : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMI_RANK", "PMIX_RANK", "MPI_LOCALNRANKS"})
    if (env_set(k)) return true;
  return false;
}

int run_mpi(Plan& plan) {
  int provided = 0;
  MPI_Init_thread(nullptr, nullptr, MPI_THREAD_SINGLE, &provided);
  int rank = 0, size = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  install_signal_handlers();
  int rc = 0;
  if (rank == 0) rc = plan.lock_folder();
  MPI_Bcast(&rc, 1, MPI_INT, 0, MPI_COMM_WORLD);
  if (rc != 0) {
    MPI_Finalize();
    return rc;
  }
  Executor ex(plan, plan.jobs);
  if (size > 1) ex.tag = "[sweep rank " + std::to_string(rank) + "]";
  place(ex, plan, rank, size);
  if (size == 1) {
    rc = run_local(plan, ex);
  } else if (rank == 0) {
    rc = coordinator(plan, ex, size);
  } else {
    worker(plan, ex);
  }
  MPI_Bcast(&rc, 1, MPI_INT, 0, MPI_COMM_WORLD);
  MPI_Finalize();
  return rc;
}

}  // namespace peritherm::sweep
#endif
