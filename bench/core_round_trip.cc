// The round trip of one cache line between two CPUs: two pinned threads hand an
// atomic counter back and forth. On the project VM this time changes by half
// while the hypervisor moves the vCPUs, and with it what two threads lose on
// the data they share; bench/run_thread_scaling.sh prints it beside its
// ratios so that each figure says which state it was measured in.
//   core_round_trip [CPU_A=0] [CPU_B=1] [ROUND_TRIPS=1000000]
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <thread>

#include <pthread.h>
#include <sched.h>

namespace
{
  bool
  pin(int cpu)
  {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(cpu, &set);
    return pthread_setaffinity_np(pthread_self(), sizeof set, &set) == 0;
  }

  alignas(64) std::atomic<long> counter{0};
} // namespace

int
main(int argc, char **argv)
{
  const int  a = argc > 1 ? std::atoi(argv[1]) : 0;
  const int  b = argc > 2 ? std::atoi(argv[2]) : 1;
  const long n = argc > 3 ? std::atol(argv[3]) : 1000000;
  if (n <= 0 || a == b)
    {
      std::fprintf(
        stderr, "core_round_trip: two different CPUs and a positive count\n");
      return 2;
    }
  bool        pinned_b = false;
  std::thread partner([&] {
    pinned_b = pin(b);
    for (long i = 0; i < n; ++i)
      {
        while (counter.load(std::memory_order_acquire) != 2 * i + 1)
          ;
        counter.store(2 * i + 2, std::memory_order_release);
      }
  });
  if (!pin(a))
    {
      std::fprintf(stderr, "core_round_trip: cannot pin to CPU %d\n", a);
      partner.detach();
      return 2;
    }
  const auto start = std::chrono::steady_clock::now();
  for (long i = 0; i < n; ++i)
    {
      counter.store(2 * i + 1, std::memory_order_release);
      while (counter.load(std::memory_order_acquire) != 2 * i + 2)
        ;
    }
  const auto end = std::chrono::steady_clock::now();
  partner.join();
  if (!pinned_b)
    {
      std::fprintf(stderr, "core_round_trip: cannot pin to CPU %d\n", b);
      return 2;
    }
  std::printf("%.1f\n",
              std::chrono::duration<double, std::nano>(end - start).count() /
                n);
  return 0;
}
