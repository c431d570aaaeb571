// The DEM's team barrier (dem/team_barrier.h): every write before wait() is
// seen after it, on the spinning path and on the sleeping (futex) path, also
// when the wait is split into arrive() and wait(ticket) and when the spin
// adapts; and how the spin adapts.
#include <catch2/catch.hpp>
#include <omp.h>

#include <chrono>
#include <vector>

#include "dem/team_barrier.h"

using shearband::dem::TeamBarrier;

namespace
{

  // Rounds of: each thread writes its slot, barrier, each thread checks every
  // slot, barrier. Returns the number of stale reads (0 when the barrier orders
  // them). Split: the first barrier as the DEM step uses it, arrive(), uneven
  // work on the thread's own data, wait(ticket).
  long
  stale_reads(int                      team,
              std::chrono::nanoseconds spin,
              int                      rounds,
              bool                     split    = false,
              bool                     adaptive = false)
  {
    TeamBarrier       barrier(team,
                        spin,
                        adaptive ? std::chrono::microseconds(1000) : spin);
    std::vector<long> slot(team * 16, -1),
      own(team * 16, 0); // 16 apart: no two threads on one line
    long stale = 0;
#pragma omp parallel num_threads(team) reduction(+ : stale)
    {
      const int t = omp_get_thread_num();
      for (int r = 0; r < rounds; ++r)
        {
          slot[t * 16] = r;
          if (split)
            {
              const unsigned ticket = barrier.arrive();
              for (int k = 0; k < (t + r) % 7 * 50; ++k)
                own[t * 16] += k;
              barrier.wait(ticket);
            }
          else
            {
              barrier.wait();
            }
          for (int u = 0; u < team; ++u)
            stale += slot[u * 16] != r;
          barrier.wait();
        }
    }
    return stale;
  }

} // namespace

TEST_CASE(
  "DEM team barrier: writes before wait are seen after it, spinning and sleeping",
  "[dem][threads]")
{
  REQUIRE(omp_get_max_threads() >= 1);
  // Spinning: the usual path on a quiet machine.
  CHECK(stale_reads(2, std::chrono::microseconds(50), 20000) == 0);
  // No spin at all: every waiter goes to FUTEX_WAIT (or finds the generation
  // already changed); a lost wake-up would hang here, a missing fence would
  // count.
  CHECK(stale_reads(2, std::chrono::nanoseconds(0), 5000) == 0);
  // More threads than the machine's two cores: waiters must sleep for progress.
  CHECK(stale_reads(4, std::chrono::microseconds(5), 2000) == 0);
  // Split into arrive and wait, with uneven work in between, spinning and
  // sleeping.
  CHECK(stale_reads(2, std::chrono::microseconds(50), 20000, true) == 0);
  CHECK(stale_reads(2, std::chrono::nanoseconds(0), 5000, true) == 0);
  CHECK(stale_reads(4, std::chrono::microseconds(5), 2000, true) == 0);
  // The spin adapting (from none: the first waits sleep), plain and split.
  CHECK(stale_reads(2, std::chrono::nanoseconds(0), 5000, false, true) == 0);
  CHECK(stale_reads(4, std::chrono::nanoseconds(0), 2000, true, true) == 0);
  // A team of one never waits.
  TeamBarrier solo(1);
  solo.wait();
  solo.wait(solo.arrive());
  CHECK(solo.size() == 1);
}

TEST_CASE(
  "DEM team barrier: the spin grows to catch a thread that came soon, shrinks for one that was away",
  "[dem][threads]")
{
  const long long us = 1000, lo = 50 * us, hi = 1000 * us;
  // After a sleep, a last thread within the maximum: 1.25 x its lateness.
  CHECK(TeamBarrier::next_spin(lo, 200 * us, lo, hi) == 250 * us);
  // Never shorter than it is for a thread that comes sooner.
  CHECK(TeamBarrier::next_spin(400 * us, 100 * us, lo, hi) == 400 * us);
  // Capped at the maximum.
  CHECK(TeamBarrier::next_spin(lo, 900 * us, lo, hi) == hi);
  // Away longer than the maximum (descheduled): halved, down to the minimum.
  CHECK(TeamBarrier::next_spin(hi, 5000 * us, lo, hi) == hi / 2);
  CHECK(TeamBarrier::next_spin(60 * us, 5000 * us, lo, hi) == lo);
  // A barrier starts at its minimum; a fixed one (minimum = maximum) stays.
  CHECK(TeamBarrier(2).spin() == std::chrono::microseconds(50));
  TeamBarrier fixed(2,
                    std::chrono::microseconds(0),
                    std::chrono::microseconds(0));
  CHECK(fixed.spin() == std::chrono::nanoseconds(0));
}
