// The pipeline's bookkeeping: the hash of a stage's inputs, the record of the
// stages in DIR/stages.json, the runner that decides whether a stage runs and
// records its outcome, a stage's typed call, and the log stream with times.
// Internal to app/ (pipeline.cc).
#pragma once

#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <streambuf>
#include <string>
#include <vector>

#include "app/cli.h"
#include "common/code_version.h"
#include "common/errors.h"
#include "common/fields_file.h"
#include "common/json_file.h"
#include "compare/stage_values.h"

namespace shearband::pipeline
{

  namespace fs = std::filesystem;
  using json   = nlohmann::json;

  // FNV-1a, 64 bit: enough to tell whether an input changed (not a security
  // hash).
  struct Hash
  {
    std::uint64_t h = 1469598103934665603ULL;
    Hash &
    add(const std::string &bytes)
    {
      for (unsigned char c : bytes)
        {
          h ^= c;
          h *= 1099511628211ULL;
        }
      h ^= 0xff; // a separator, so ("ab", "c") differs from ("a", "bc")
      h *= 1099511628211ULL;
      return *this;
    }
    Hash &
    add_file(const std::string &path)
    {
      std::ifstream f(path, std::ios::binary);
      if (!f)
        throw RunError("cannot read " + path);
      std::ostringstream s;
      s << f.rdbuf();
      return add(s.str());
    }
    // The numbers of a fields/prediction file (not its bytes: HDF5 files
    // carry metadata, such as object times, that differ between identical
    // contents).
    Hash &
    add_fields(const std::string &path)
    {
      const FieldsData d       = read_fields(path);
      auto             numbers = [&](const std::vector<double> &v) {
        return add(std::string(reinterpret_cast<const char *>(v.data()),
                               v.size() * sizeof(double)));
      };
      numbers(d.r);
      numbers(d.z);
      for (const auto &[name, v] : d.fields)
        add(name), numbers(v);
      for (const auto &[name, v] : d.windows)
        add(name), numbers(v);
      numbers(d.band_R_c);
      numbers(d.band_W);
      return *this;
    }
    std::string
    hex() const
    {
      char b[17];
      std::snprintf(b, sizeof b, "%016llx", (unsigned long long)h);
      return b;
    }
  };



  // A stream buffer that writes to the console as it is and to the log with
  // the time at the start of each line.
  class TimedTee : public std::streambuf
  {
  public:
    TimedTee(std::streambuf *console, std::streambuf *log)
      : console_(console)
      , log_(log)
    {}

  protected:
    int
    overflow(int c) override
    {
      if (c == traits_type::eof())
        return traits_type::not_eof(c);
      if (line_start_)
        {
          const std::time_t t = std::time(nullptr);
          char              stamp[16];
          std::strftime(stamp, sizeof stamp, "%H:%M:%S ", std::gmtime(&t));
          log_->sputn(stamp, std::streamsize(std::strlen(stamp)));
        }
      line_start_ = c == '\n';
      log_->sputc(char(c));
      return console_->sputc(char(c));
    }
    int
    sync() override
    {
      log_->pubsync();
      return console_->pubsync();
    }

  private:
    std::streambuf *console_, *log_;
    bool            line_start_ = true;
  };

  // The record of what was done, DIR/stages.json: stage name -> {hash,
  // status, wall_seconds, message}.
  class StageBook
  {
  public:
    explicit StageBook(const std::string &dir)
      : path_((fs::path(dir) / "stages.json").string())
    {
      if (fs::exists(path_))
        book_ = read_json_file(path_);
      if (!book_.is_object())
        book_ = json::object();
    }
    // --force[=STAGE]: "all", or a stage name, which also forces the stages
    // named NAME_... .
    void
    force(const std::vector<std::string> &stages)
    {
      force_ = stages;
    }
    bool
    forced(const std::string &stage) const
    {
      for (const auto &f : force_)
        if (f == "all" || stage == f || stage.rfind(f + "_", 0) == 0)
          return true;
      return false;
    }
    bool
    up_to_date(const std::string              &stage,
               const std::string              &hash,
               const std::vector<std::string> &outputs) const
    {
      if (forced(stage))
        return false;
      if (!book_.contains(stage) || book_[stage].value("hash", "") != hash)
        return false;
      for (const auto &o : outputs)
        if (!fs::exists(o))
          return false;
      return true;
    }
    // A stage recorded under the hash FROM (inputs an older code hashed
    // differently) is recorded under TO, done or started as it was.
    void
    rehash(const std::string &stage,
           const std::string &from,
           const std::string &to)
    {
      if (!book_.contains(stage) || from == to)
        return;
      bool changed = false;
      for (const char *key : {"hash", "started_hash"})
        if (book_[stage].value(key, "") == from)
          {
            book_[stage][key] = to;
            changed           = true;
          }
      if (changed)
        save();
    }
    bool
    started_with(const std::string &stage, const std::string &hash) const
    {
      return !forced(stage) && book_.contains(stage) &&
             book_[stage].value("started_hash", "") == hash;
    }
    const json &
    entry(const std::string &stage) const
    {
      return book_.at(stage);
    }
    bool
    has(const std::string &stage) const
    {
      return book_.contains(stage);
    }
    void
    start(const std::string &stage, const std::string &hash)
    {
      book_[stage]["started_hash"] = hash;
      book_[stage]["hash"]         = "";
      save();
    }
    void
    finish(const std::string &stage,
           const std::string &hash,
           const std::string &status,
           double             seconds,
           const std::string &message)
    {
      book_[stage]["hash"]         = hash;
      book_[stage]["status"]       = status;
      book_[stage]["wall_seconds"] = seconds;
      book_[stage]["message"]      = message;
      book_[stage]["finished"]     = now_utc();
      book_[stage]["code"]         = code_identity();
      save();
    }
    json
    all() const
    {
      return book_;
    }

  private:
    std::vector<std::string> force_;
    void
    save() const
    {
      write_json_file(path_, book_);
    }
    std::string path_;
    json        book_;
  };

  struct StageResult
  {
    int         status;
    std::string out, err;
    double      seconds;
  };


  // A stage as a typed call into its library, in-process: its output lines
  // on OUT (and kept), its one-line error and exit status as the command line
  // gives them (cli::guarded), its wall time.
  template <class Call>
  StageResult
  call_stage(std::ostream &out, Call &&call)
  {
    std::ostringstream o, e;
    const auto         t0     = std::chrono::steady_clock::now();
    const int          status = cli::guarded(e, [&] {
      call(o);
      return 0;
    });
    const double       seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0)
        .count();
    out << o.str();
    return {status, o.str(), e.str(), seconds};
  }


  // What a stage's action reports: its status ("done", "not identifiable",
  // "failed") and a one-line message; a nonzero exit stops the run, and the
  // stage is redone next time. A failure that is a result (a law the solver
  // cannot solve) keeps its hash and is not redone.
  struct StageOutcome
  {
    std::string status = "done";
    std::string message;
    int         exit = 0;
  };

  // A stage for the book: the hash of its inputs, the files that must exist
  // for it to be up to date, and the result a "done" stage leaves (one whose
  // result is missing is redone; "" when the outputs say it all).
  struct StageSpec
  {
    std::string              name, hash;
    std::vector<std::string> outputs;
    std::string              result;
  };

  // Every stage's bookkeeping, once: whether it is up to date, and the
  // start, the timed action and the finish in stages.json.
  class StageRunner
  {
  public:
    StageRunner(StageBook &book, std::ostream &out)
      : book_(book)
      , out_(out)
    {}
    void
    note(const std::string &stage, const std::string &what) const
    {
      out_ << "[run] " << stage << ": " << what << "\n";
    }
    bool
    up_to_date(const StageSpec &stage) const
    {
      return book_.up_to_date(stage.name, stage.hash, stage.outputs) &&
             (stage.result.empty() || status(stage) != "done" ||
              fs::exists(stage.result));
    }
    std::string
    status(const StageSpec &stage) const
    {
      return book_.entry(stage.name).value("status", "");
    }
    // Runs the stage unless it is up to date; the action's exit code.
    template <class Action>
    int
    run(const StageSpec &stage, Action &&action)
    {
      if (up_to_date(stage))
        {
          note(stage.name,
               stage.result.empty() ? "up to date" :
                                      "up to date (" + status(stage) + ")");
          return 0;
        }
      book_.start(stage.name, stage.hash);
      return execute(stage, action);
    }
    // The action, timed, and its outcome in the book (the caller has
    // decided that it runs).
    template <class Action>
    int
    execute(const StageSpec &stage, Action &&action)
    {
      const auto         t0      = std::chrono::steady_clock::now();
      const StageOutcome outcome = action();
      const double       seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0)
          .count();
      book_.finish(stage.name,
                   outcome.exit != 0 ? "" : stage.hash,
                   outcome.status,
                   seconds,
                   outcome.message);
      return outcome.exit;
    }

  private:
    StageBook    &book_;
    std::ostream &out_;
  };

  std::string
  last_line(const std::string &s)
  {
    std::string t = s;
    while (!t.empty() && t.back() == '\n')
      t.pop_back();
    const auto k = t.rfind('\n');
    return k == std::string::npos ? t : t.substr(k + 1);
  }


} // namespace shearband::pipeline
