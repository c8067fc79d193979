// Tests of sysid/files.hpp: bounded reading, outputs that never replace an input, report
// directories that never delete a file the tool did not write, stale temporaries, and
// WriteFileAtomically through symbolic links.
#include "sysid/files.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <boost/test/unit_test.hpp>
#include <filesystem>
#include <string>

#include "sysid/csv.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using test_util::MessageContains;
using test_util::ReadText;
using test_util::TempDir;
using test_util::WriteText;

namespace {
int Entries(const fs::path& dir) {
  int count = 0;
  for ([[maybe_unused]] const auto& entry : fs::directory_iterator(dir)) ++count;
  return count;
}
}  // namespace

BOOST_AUTO_TEST_SUITE(files)

BOOST_AUTO_TEST_CASE(bounded_reading_refuses_endless_and_oversized_inputs) {
  const TempDir dir;
  sysid::InputLimits limits;
  limits.max_bytes = 1000;
  limits.max_line_bytes = 100;
  // A regular file over the size limit is refused from its size.
  WriteText(dir / "big.csv", std::string(1001, '1'));
  BOOST_CHECK_EXCEPTION(sysid::ReadFileBounded(dir / "big.csv", limits), std::runtime_error,
                        MessageContains("big.csv: the file has 1001 bytes, more than the 1000 bytes"));
  // A line over the line limit, with the line number.
  WriteText(dir / "long.csv", "t,x\n" + std::string(150, '1') + "\n");
  BOOST_CHECK_EXCEPTION(sysid::ReadFileBounded(dir / "long.csv", limits), std::runtime_error,
                        MessageContains("long.csv: line 2 is longer than 100 bytes"));
  // /dev/zero never ends and has no line break: refused at the line limit, at once.
  BOOST_CHECK_EXCEPTION(sysid::ReadFileBounded("/dev/zero", limits), std::runtime_error,
                        MessageContains("/dev/zero: line 1 is longer than 100 bytes"));
  // An endless stream of short lines is refused at the size limit (default limits: a few ms).
  limits.max_line_bytes = 10;
  BOOST_CHECK_EXCEPTION(sysid::ReadFileBounded("/dev/zero", limits), std::runtime_error,
                        MessageContains("line 1"));
  // Within the limits the text comes back whole.
  WriteText(dir / "ok.csv", "t,x\n0,1\n");
  BOOST_TEST(sysid::ReadFileBounded(dir / "ok.csv", limits) == "t,x\n0,1\n");
  BOOST_CHECK_EXCEPTION(sysid::ReadFileBounded(dir.path(), limits), std::runtime_error,
                        MessageContains("is a directory"));
  limits.max_bytes = 0;
  BOOST_CHECK_THROW(limits.Validate(), std::invalid_argument);
  // The documented defaults (README, docs/CLI.md).
  BOOST_TEST(sysid::InputLimits{}.max_bytes == std::size_t{2} << 30);
  BOOST_TEST(sysid::InputLimits{}.max_line_bytes == std::size_t{64} << 20);
}

BOOST_AUTO_TEST_CASE(an_output_that_is_an_input_is_refused_by_device_and_inode) {
  const TempDir dir;
  const fs::path data = dir / "data.csv";
  WriteText(data, "t,x\n0,1\n");
  // The same path, another spelling, a symbolic link and a hard link all name the input.
  fs::create_symlink(data, dir / "link.csv");
  fs::create_hard_link(data, dir / "hard.csv");
  const fs::path dotted = dir.path() / "." / "data.csv";
  for (const fs::path& output : {data, dotted, dir / "link.csv", dir / "hard.csv"}) {
    BOOST_CHECK_EXCEPTION(sysid::RefuseOutputOverInput(output, {dir / "other.json", data}, "-o"),
                          std::invalid_argument, MessageContains("is the input"));
  }
  // A new file, another existing file, stdout: fine.
  WriteText(dir / "other.csv", "x");
  BOOST_CHECK_NO_THROW(sysid::RefuseOutputOverInput(dir / "new.csv", {data}, "-o"));
  BOOST_CHECK_NO_THROW(sysid::RefuseOutputOverInput(dir / "other.csv", {data}, "-o"));
  BOOST_CHECK_NO_THROW(sysid::RefuseOutputOverInput("-", {data}, "-o"));
  BOOST_TEST(ReadText(data) == "t,x\n0,1\n");
}

BOOST_AUTO_TEST_CASE(partial_output_names_say_so) {
  BOOST_TEST(sysid::PartialOutputPath("run.csv") == fs::path("run.partial.csv"));
  BOOST_TEST(sysid::PartialOutputPath("a/b/out") == fs::path("a/b/out.partial"));
  BOOST_TEST(sysid::PartialOutputPath("model.v2.json") == fs::path("model.v2.partial.json"));
}

BOOST_AUTO_TEST_CASE(writing_through_a_symlink_replaces_the_target_and_keeps_the_link) {
  const TempDir dir;
  WriteText(dir / "target.csv", "old\n");
  ::chmod((dir / "target.csv").c_str(), 0640);
  fs::create_symlink("target.csv", dir / "link.csv");  // relative, as users make them
  sysid::WriteFileAtomically(dir / "link.csv", "new\n");
  BOOST_TEST(fs::is_symlink(dir / "link.csv"));
  BOOST_TEST(ReadText(dir / "target.csv") == "new\n");
  struct stat status {};
  BOOST_REQUIRE(::stat((dir / "target.csv").c_str(), &status) == 0);
  BOOST_TEST((status.st_mode & 0777) == 0640u);  // the user's permissions stay
  BOOST_TEST(Entries(dir.path()) == 2);  // no temporary left
}

BOOST_AUTO_TEST_CASE(temporaries_of_a_killed_writer_are_removed_on_the_next_write) {
  const TempDir dir;
  // A temporary of a process that no longer runs (a child that exited), and one of ours (alive).
  const pid_t child = ::fork();
  if (child == 0) ::_exit(0);
  int status = 0;
  ::waitpid(child, &status, 0);
  const std::string dead = ".checkpoint.bin.tmp." + std::to_string(child) + ".0";
  const std::string alive = ".checkpoint.bin.tmp." + std::to_string(::getpid()) + ".99";
  WriteText(dir / dead, "half a checkpoint");
  WriteText(dir / alive, "being written");
  WriteText(dir / ".checkpoint.bin.tmp.notapid", "not ours");
  sysid::WriteFileAtomically(dir / "checkpoint.bin", "whole");
  BOOST_TEST(!fs::exists(dir / dead));
  BOOST_TEST(fs::exists(dir / alive));
  BOOST_TEST(fs::exists(dir / ".checkpoint.bin.tmp.notapid"));
  BOOST_TEST(ReadText(dir / "checkpoint.bin") == "whole");
}

BOOST_AUTO_TEST_CASE(a_report_directory_never_touches_files_it_did_not_write) {
  const TempDir dir;
  // The working directory of a user, with inputs: refused, nothing changes.
  WriteText(dir / "data.csv", "t,x\n0,1\n");
  BOOST_CHECK_EXCEPTION(sysid::ReportDirectory(dir.path(), "diagnose"), std::invalid_argument,
                        MessageContains("not a sindy report"));
  BOOST_CHECK_EXCEPTION(sysid::ReportDirectory(dir / "data.csv", "diagnose"),
                        std::invalid_argument, MessageContains("is not a directory"));
  BOOST_TEST(Entries(dir.path()) == 1);
  // A new directory gets the whole report at once, with the marker.
  {
    sysid::ReportDirectory report(dir / "report", "diagnose");
    report.Write("report.md", "first\n");
    report.Write("residuals.csv", "a\n");
    const auto names = report.Commit();
    BOOST_TEST(names.size() == 2u);
  }
  BOOST_TEST(ReadText(dir / "report" / "report.md") == "first\n");
  BOOST_TEST(fs::exists(dir / "report" / sysid::ReportDirectory::kMarker));
  // Our report again: ours replaced or removed, the user's file left alone.
  WriteText(dir / "report" / "notes.txt", "mine\n");
  {
    sysid::ReportDirectory report(dir / "report", "diagnose");
    report.Write("report.md", "second\n");
    report.Commit();
  }
  BOOST_TEST(ReadText(dir / "report" / "report.md") == "second\n");
  BOOST_TEST(!fs::exists(dir / "report" / "residuals.csv"));
  BOOST_TEST(ReadText(dir / "report" / "notes.txt") == "mine\n");
  // A report that is never committed (an error half-way) leaves no trace.
  {
    sysid::ReportDirectory report(dir / "report", "diagnose");
    report.Write("report.md", "third\n");
  }
  BOOST_TEST(ReadText(dir / "report" / "report.md") == "second\n");
  BOOST_TEST(Entries(dir.path()) == 2);  // data.csv and report/: no staging directory left
  // An empty directory becomes a report.
  fs::create_directories(dir / "empty");
  sysid::ReportDirectory empty(dir / "empty", "compare");
  empty.Write("metrics.csv", "m\n");
  empty.Commit();
  BOOST_TEST(ReadText(dir / "empty" / "metrics.csv") == "m\n");
}

// A file the user saved meanwhile under a name the new report also writes is never replaced:
// Commit refuses, names the file and keeps the new report in its staging directory.
BOOST_AUTO_TEST_CASE(a_report_never_replaces_a_file_the_user_saved_under_its_name) {
  const TempDir dir;
  {
    sysid::ReportDirectory report(dir / "out", "compare");
    report.Write("metrics.csv", "m\n");
    report.Commit();
  }
  WriteText(dir / "out" / "residuals.csv", "the user's\n");  // not listed by the marker
  sysid::ReportDirectory report(dir / "out", "diagnose");
  report.Write("residuals.csv", "new\n");
  BOOST_CHECK_EXCEPTION(report.Commit(), std::invalid_argument,
                        MessageContains("residuals.csv exists and is not a file of an earlier "
                                        "report of ours; the new report is kept in"));
  BOOST_TEST(ReadText(dir / "out" / "residuals.csv") == "the user's\n");
  BOOST_TEST(ReadText(report.staging() / "residuals.csv") == "new\n");
  // A marker that is a symbolic link is not trusted.
  const TempDir other;
  fs::create_directories(other / "rep");
  fs::create_symlink(dir / "out" / "metrics.csv", other / "rep" / sysid::ReportDirectory::kMarker);
  BOOST_CHECK_EXCEPTION(sysid::ReportDirectory(other / "rep", "compare"), std::invalid_argument,
                        MessageContains("is not a regular file"));
}

BOOST_AUTO_TEST_SUITE_END()
