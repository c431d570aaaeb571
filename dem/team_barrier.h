#pragma once
// A barrier for the threads of one parallel region: it spins for a bounded
// time and then sleeps on a futex until the last thread arrives.
//
// Why not `#pragma omp barrier`: libgomp spins up to GOMP_SPINCOUNT = 300,000
// iterations (milliseconds) before it sleeps. When another process shares the
// two cores, one of our two threads is descheduled for a time slice at a time
// and the other spins that slice away at every barrier of a step (many times
// slower: bench/notes/2026-12-17-dem-threads.md); GOMP_SPINCOUNT cannot be set
// from inside the program, libgomp reads it before main.
//
// The spin adapts between a minimum and a maximum (next_spin). A thread that
// slept although the last one came within the maximum would have done better
// spinning: a sleeping vCPU can take far longer to wake than the wait itself.
// A last thread later than the maximum makes the spin shrink again. And while
// our threads wait for a core in the kernel's run queue (another process wants
// the cores: /proc/thread-self/schedstat), the barrier spins only the minimum:
// spinning then takes the core that the late thread is waiting for.
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <climits>
#include <cstdio>

#include <linux/futex.h>

namespace shearband::dem
{

  class TeamBarrier
  {
  public:
    explicit TeamBarrier(
      int                      team,
      std::chrono::nanoseconds min_spin = std::chrono::microseconds(50),
      std::chrono::nanoseconds max_spin = std::chrono::microseconds(1000))
      : team_(team)
      , min_spin_(min_spin.count())
      , max_spin_(std::max(min_spin, max_spin).count())
      , spin_(min_spin_)
    {}
    int
    size() const
    {
      return team_;
    }
    // How long a waiter spins now before it sleeps.
    std::chrono::nanoseconds
    spin() const
    {
      return std::chrono::nanoseconds(spin_.load(std::memory_order_relaxed));
    }

    // The spin after a wait that slept, the last thread having come `late`
    // after the waiter: long enough to have caught it (with a margin), or, if
    // it came after max_spin, half (never below min_spin).
    static long long
    next_spin(long long spin,
              long long late,
              long long min_spin,
              long long max_spin)
    {
      if (late > max_spin)
        return std::max(min_spin, spin / 2);
      return std::min(max_spin, std::max(spin, late + late / 4));
    }

    // Every thread's writes before wait() are visible to every thread after it.
    void
    wait()
    {
      wait(arrive());
    }

    // The two halves of wait(), for work in between that needs nobody else's: a
    // thread's writes before arrive() are visible to every thread after its
    // wait(ticket). Each thread calls wait(ticket) before it arrives again.
    unsigned
    arrive()
    {
      if (team_ <= 1)
        return 0;
      const unsigned gen = generation_.load(std::memory_order_acquire);
      if (adaptive())
        watch_run_queue();
      if (arrived_.fetch_add(1, std::memory_order_acq_rel) == team_ - 1)
        {
          arrived_.store(0, std::memory_order_relaxed);
          if (adaptive())
            released_.store(now_ns(), std::memory_order_relaxed);
          generation_.fetch_add(1, std::memory_order_seq_cst);
          if (sleepers_.load(std::memory_order_seq_cst) > 0)
            wake_all();
        }
      return gen;
    }

    void
    wait(unsigned gen)
    {
      if (team_ <= 1)
        return;
      const long long start = now_ns();
      const bool      crowded =
        start < crowded_until_.load(std::memory_order_relaxed);
      const long long spin =
        crowded ? min_spin_ : spin_.load(std::memory_order_relaxed);
      for (unsigned k = 1;; ++k)
        {
          if (generation_.load(std::memory_order_acquire) != gen)
            return;
          relax();
          if ((k & 63) == 0 && now_ns() - start > spin)
            break;
        }
      // Sleep. The waker bumps the generation before it reads sleepers_, and we
      // count ourselves before we re-read the generation (both seq_cst), and
      // FUTEX_WAIT returns at once if the word has changed: no wake-up is lost.
      sleepers_.fetch_add(1, std::memory_order_seq_cst);
      while (generation_.load(std::memory_order_seq_cst) == gen)
        sleep_while(gen);
      sleepers_.fetch_sub(1, std::memory_order_relaxed);
      // released_ holds this release until this thread arrives again: the
      // next one needs it.
      if (adaptive() && !crowded)
        spin_.store(next_spin(spin,
                              released_.load(std::memory_order_relaxed) - start,
                              min_spin_,
                              max_spin_),
                    std::memory_order_relaxed);
    }

  private:
    bool
    adaptive() const
    {
      return max_spin_ > min_spin_;
    }
    // Every 20 ms, each thread reads how long it waited in the kernel's run
    // queue since its last look. Above 10 % of that time the cores count as
    // crowded for the next 60 ms: alone, our threads queue only briefly on
    // wake-ups; next to another busy process, for a large part of the time.
    // Without the file they always count as crowded.
    static void
    watch_run_queue()
    {
      struct Look
      {
        long long at = 0, queued = 0;
      };
      thread_local Look last;
      const long long   now = now_ns();
      if (now - last.at < 20'000'000)
        return;
      long long queued = -1; // the file: time on a core, time queued (ns), ...
      if (std::FILE *f = std::fopen("/proc/thread-self/schedstat", "r"))
        {
          if (std::fscanf(f, "%*s %lld", &queued) != 1)
            queued = -1;
          std::fclose(f);
        }
      const bool crowded =
        queued < 0 ||
        (last.at > 0 && 10 * (queued - last.queued) > now - last.at);
      if (crowded)
        crowded_until_.store(now + 60'000'000, std::memory_order_relaxed);
      last = {now, queued};
    }
    static long long
    now_ns()
    {
      return std::chrono::duration_cast<std::chrono::nanoseconds>(
               std::chrono::steady_clock::now().time_since_epoch())
        .count();
    }
    static void
    relax()
    {
#if defined(__x86_64__) || defined(__i386__)
      __builtin_ia32_pause();
#endif
    }
    int *
    word()
    {
      return reinterpret_cast<int *>(&generation_);
    }
    void
    sleep_while(unsigned gen)
    {
      syscall(
        SYS_futex, word(), FUTEX_WAIT_PRIVATE, int(gen), nullptr, nullptr, 0);
    }
    void
    wake_all()
    {
      syscall(
        SYS_futex, word(), FUTEX_WAKE_PRIVATE, INT_MAX, nullptr, nullptr, 0);
    }

    static_assert(sizeof(std::atomic<unsigned>) == sizeof(int),
                  "the futex word is a 32-bit int");
    const int       team_;
    const long long min_spin_, max_spin_; // ns
    alignas(64) std::atomic<int> arrived_{0};
    alignas(64) std::atomic<unsigned> generation_{0};
    std::atomic<int>       sleepers_{0};
    std::atomic<long long> released_{0}; // ns, of the last release
    // ns; for the whole process: every team shares the cores
    static inline std::atomic<long long> crowded_until_{0};
    alignas(64) std::atomic<long long> spin_;
  };

} // namespace shearband::dem
