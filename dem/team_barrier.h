#pragma once
// A barrier for the threads of one parallel region: it spins for a short,
// bounded time and then sleeps on a futex until the last thread arrives.
//
// Why not `#pragma omp barrier`: libgomp spins up to GOMP_SPINCOUNT = 300,000
// iterations (milliseconds) before it sleeps. When another process shares the
// two cores, one of our two threads is descheduled for a time slice at a time
// and the other spins that slice away at every barrier of a step (many times
// slower: bench/notes/2026-12-17-dem-threads.md); GOMP_SPINCOUNT cannot be set
// from inside the program, libgomp reads it before main. A step's barriers wait
// a few microseconds on a quiet machine, so a 50 us spin almost never sleeps.
#include <sys/syscall.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <climits>

#include <linux/futex.h>

namespace shearband::dem
{

  class TeamBarrier
  {
  public:
    explicit TeamBarrier(
      int                      team,
      std::chrono::nanoseconds spin = std::chrono::microseconds(50))
      : team_(team)
      , spin_(spin)
    {}
    int
    size() const
    {
      return team_;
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
      if (arrived_.fetch_add(1, std::memory_order_acq_rel) == team_ - 1)
        {
          arrived_.store(0, std::memory_order_relaxed);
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
      const auto start = std::chrono::steady_clock::now();
      for (unsigned k = 1;; ++k)
        {
          if (generation_.load(std::memory_order_acquire) != gen)
            return;
          relax();
          if ((k & 63) == 0 && std::chrono::steady_clock::now() - start > spin_)
            break;
        }
      // Sleep. The waker bumps the generation before it reads sleepers_, and we
      // count ourselves before we re-read the generation (both seq_cst), and
      // FUTEX_WAIT returns at once if the word has changed: no wake-up is lost.
      sleepers_.fetch_add(1, std::memory_order_seq_cst);
      while (generation_.load(std::memory_order_seq_cst) == gen)
        sleep_while(gen);
      sleepers_.fetch_sub(1, std::memory_order_relaxed);
    }

  private:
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
    const int                      team_;
    const std::chrono::nanoseconds spin_;
    alignas(64) std::atomic<int> arrived_{0};
    alignas(64) std::atomic<unsigned> generation_{0};
    std::atomic<int> sleepers_{0};
  };

} // namespace shearband::dem
