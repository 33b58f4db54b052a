// H5File: round trip of every dataset type and attribute kind, groups created
// on demand, overwrite, clean RunErrors without HDF5's own stderr output;
// checkpoints and atomic text files.
#include <catch2/catch.hpp>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <thread>

#include "core/error.hpp"
#include "io/atomic_file.hpp"
#include "io/checkpoint.hpp"
#include "io/h5.hpp"
#include "unit/io_test_util.hpp"

using namespace peritherm;
using io_test::TempDir;

TEST_CASE("H5File round-trips every dataset type bit for bit", "[io][h5]") {
  TempDir dir("h5rt");
  const std::string path = dir / "rt.h5";
  const std::vector<double> d = {0.0, -1.5, 3.141592653589793, 1e-300, std::numeric_limits<double>::max(),
                                 -0.0, std::numeric_limits<double>::denorm_min()};
  const std::vector<std::uint32_t> u32 = {0u, 1u, 0xFFFFFFFFu, 0x80000000u, 12345u, 7u};
  const std::vector<std::uint8_t> u8 = {0, 1, 254, 255};
  const std::vector<std::int64_t> i64 = {0, -1, std::numeric_limits<std::int64_t>::min(),
                                         std::numeric_limits<std::int64_t>::max()};
  const std::string text = "line one\nline: two # with yaml-ish chars\n\xc3\xa9t\xc3\xa9 (UTF-8)\n";
  {
    H5File f = H5File::create(path);
    REQUIRE(f.is_open());
    f.write("/a/b/c/doubles", d);  // intermediate groups on demand
    f.write("/ints/u32", u32, {3, 2});
    f.write("/ints/u8", u8);
    f.write("/ints/i64", i64);
    f.write("empty", std::span<const double>{});  // relative name = under "/"
    f.write_string("/text/var", text);
    f.write_string_fixed("/text/fixed", "fixed length");
    f.write_string("/text/empty", "");
    f.attr("/", "version", std::string("0.1.0"));
    f.attr("/a/b", "pi", 3.25);
    f.attr("/a/b", "n", static_cast<long long>(-42));
    f.attr("/new/group", "flag", static_cast<long long>(1));  // group created for the attribute
    f.attr("/ints/u32", "on_dataset", std::string("yes"));   // attribute on a dataset
    f.close();
    REQUIRE_FALSE(f.is_open());
  }
  H5File f = H5File::open_read(path);
  // Exact equality: HDF5 stores IEEE doubles and integers without conversion.
  CHECK(f.read_doubles("/a/b/c/doubles") == d);
  CHECK(std::signbit(f.read_doubles("/a/b/c/doubles")[5]));
  CHECK(f.read_u32("/ints/u32") == u32);
  CHECK(f.dims("/ints/u32") == std::vector<std::size_t>{3, 2});
  CHECK(f.read_u8("/ints/u8") == u8);
  CHECK(f.read_i64("/ints/i64") == i64);
  CHECK(f.read_doubles("/empty").empty());
  CHECK(f.dims("/empty") == std::vector<std::size_t>{0});
  CHECK(f.read_string("/text/var") == text);
  CHECK(f.read_string("/text/fixed") == "fixed length");
  CHECK(f.read_string("/text/empty").empty());
  CHECK(f.attr_string("/", "version") == "0.1.0");
  CHECK(f.attr_double("/a/b", "pi") == 3.25);
  CHECK(f.attr_int("/a/b", "n") == -42);
  CHECK(f.attr_int("/new/group", "flag") == 1);
  CHECK(f.attr_string("/ints/u32", "on_dataset") == "yes");
  CHECK(f.has_attr("/a/b", "pi"));
  CHECK_FALSE(f.has_attr("/a/b", "nope"));
  CHECK(f.exists("/a/b/c/doubles"));
  CHECK(f.exists("/a/b/c"));
  CHECK_FALSE(f.exists("/a/x"));
  CHECK_FALSE(f.exists("/a/b/c/doubles/below_a_dataset"));
  CHECK_FALSE(f.exists("/nope/deeper/still"));
  CHECK(f.children("/") == std::vector<std::string>{"a", "empty", "ints", "new", "text"});
  CHECK(f.children("/ints") == std::vector<std::string>{"i64", "u32", "u8"});
  CHECK(f.is_group("/a/b"));
  CHECK_FALSE(f.is_group("/ints/u8"));
}

TEST_CASE("H5File overwrites datasets and attributes, series resize without growth", "[io][h5]") {
  TempDir dir("h5ow");
  const std::string path = dir / "ow.h5";
  H5File f = H5File::create(path);
  f.write("/x", std::vector<double>{1, 2, 3});
  f.write("/x", std::vector<double>{4, 5, 6});           // same shape: in place
  f.write("/x", std::vector<double>{7, 8, 9, 10}, {2, 2});  // new shape: replaced
  f.write("/x", std::vector<std::uint32_t>{1, 2});        // new type: replaced
  CHECK(f.read_u32("/x") == std::vector<std::uint32_t>{1, 2});
  f.attr("/", "a", 1.0);
  f.attr("/", "a", std::string("now a string"));
  CHECK(f.attr_string("/", "a") == "now a string");
  f.write_string("/s", "first");
  f.write_string("/s", "second");
  CHECK(f.read_string("/s") == "second");

  // A series rewritten 2000 times with a growing length stays one resizable dataset.
  std::vector<double> v;
  for (int i = 0; i < 2000; ++i) {
    v.push_back(i);
    f.write_series("/stats/x", v);
  }
  CHECK(f.read_doubles("/stats/x") == v);
  f.write_series("/stats/x", std::vector<double>{1.0});  // shrink
  CHECK(f.read_doubles("/stats/x") == std::vector<double>{1.0});
  CHECK(f.remove("/stats"));
  CHECK_FALSE(f.remove("/stats"));
  CHECK_FALSE(f.exists("/stats/x"));
  f.close();
  // 2000 rewrites of a <= 16 kB series: the file stays far below 2000 copies
  // (16 MB); the bound of 1 MB leaves room for HDF5's metadata.
  CHECK(std::filesystem::file_size(path) < 1u << 20);
}

TEST_CASE("H5File compression round-trips and keeps values exact", "[io][h5]") {
  TempDir dir("h5z");
  std::vector<double> big(200000);
  for (std::size_t i = 0; i < big.size(); ++i) big[i] = std::sin(0.001 * i);
  std::vector<std::uint32_t> bits(100000, 0xFFFFFFFFu);
  const std::string p = dir / "z.h5";
  {
    H5File f = H5File::create(p);
    f.set_deflate(1);
    f.write("/big", big, {big.size() / 2, 2});
    f.write("/bits", bits);
    f.close();
  }
  H5File f = H5File::open_read(p);
  CHECK(f.read_doubles("/big") == big);  // lossless: exact
  CHECK(f.read_u32("/bits") == bits);
  // All-ones bond words compress by orders of magnitude: the file holds the
  // 1.6 MB of doubles (hardly compressible) plus far less than 400 kB for bits.
  CHECK(std::filesystem::file_size(p) < big.size() * 8 + 100000);
  CHECK_THROWS_AS(H5File().set_deflate(12), RunError);
}

TEST_CASE("H5File errors are clean RunErrors and HDF5 prints nothing", "[io][h5][errors]") {
  TempDir dir("h5err");
  std::string msg;
  const std::string err = io_test::capture_stderr([&] {
    try {
      H5File::open_read(dir / "missing.h5");
    } catch (const RunError& e) {
      msg = e.what();
    }
  });
  CHECK(msg.find("missing.h5") != std::string::npos);
  CHECK(msg.find("no such file") != std::string::npos);
  CHECK(err.empty());

  // Not an HDF5 file.
  {
    std::ofstream(dir / "junk.h5") << "this is not HDF5";
  }
  std::string msg2, msg3, msg4, msg5, msg6;
  const std::string err2 = io_test::capture_stderr([&] {
    try {
      H5File::open_rw(dir / "junk.h5");
    } catch (const RunError& e) {
      msg2 = e.what();
    }
    // Creating in a directory that does not exist goes through HDF5 itself.
    try {
      H5File::create(dir / "no/such/dir/x.h5");
    } catch (const RunError& e) {
      msg3 = e.what();
    }
    H5File f = H5File::create(dir / "ok.h5");
    f.write("/d", std::vector<double>{1, 2});
    try {
      (void)f.read_doubles("/nope");
    } catch (const RunError& e) {
      msg4 = e.what();
    }
    try {
      (void)f.read_string("/d");  // numeric, not a string
    } catch (const RunError& e) {
      msg5 = e.what();
    }
    try {
      f.write("/d/below", std::vector<double>{1});  // a dataset cannot hold children
    } catch (const RunError& e) {
      msg6 = e.what();
    }
    CHECK_THROWS_AS(f.attr_double("/", "none"), RunError);
    CHECK_THROWS_AS(f.write("/w", std::vector<double>{1, 2, 3}, {2, 2}), RunError);  // dims mismatch
    f.close();
    H5File r = H5File::open_read(dir / "ok.h5");
    CHECK_THROWS_AS(r.write("/e", std::vector<double>{1}), RunError);  // read-only
  });
  CHECK(msg2.find("junk.h5") != std::string::npos);
  CHECK(msg2.find("not an HDF5 file") != std::string::npos);
  CHECK(msg3.find("x.h5") != std::string::npos);
  CHECK(msg3.find("cannot create") != std::string::npos);
  CHECK(msg4.find("/nope") != std::string::npos);
  CHECK(msg5.find("/d") != std::string::npos);
  CHECK(msg6.find("/d/below") != std::string::npos);
  INFO("stderr was: " << err2);
  CHECK(err2.empty());
}

TEST_CASE("Checkpoint files are written atomically and recognised", "[io][checkpoint]") {
  TempDir dir("ckpt");
  const std::string path = dir / "run.ckpt.h5";
  write_checkpoint_file(path, [](CheckpointWriter& w) {
    w.write("u", std::vector<double>{1.5, -2.5});
    w.write("bonds", std::vector<std::uint32_t>{0xF0F0F0F0u});
    w.write("fixed", std::vector<std::uint8_t>{1, 0});
    w.write("step", std::vector<std::int64_t>{17});
    w.write_string("deck", "a: 1\n");
    CheckpointWriter s = w.sub("thermal");
    s.write("T", std::vector<double>{300.0});
  });
  CHECK(std::filesystem::exists(path));
  CHECK_FALSE(std::filesystem::exists(path + ".tmp"));
  {
    H5File f = open_checkpoint(path);
    CheckpointReader r(f, "");
    CHECK(r.has("u"));
    CHECK_FALSE(r.has("v"));
    CHECK(r.doubles("u") == std::vector<double>{1.5, -2.5});
    CHECK(r.u32("bonds") == std::vector<std::uint32_t>{0xF0F0F0F0u});
    CHECK(r.u8("fixed") == std::vector<std::uint8_t>{1, 0});
    CHECK(r.i64("step") == std::vector<std::int64_t>{17});
    CHECK(r.string("deck") == "a: 1\n");
    CHECK(r.sub("thermal").doubles("T") == std::vector<double>{300.0});
  }
  // A fill that fails leaves the previous checkpoint untouched and no .tmp.
  CHECK_THROWS_AS(write_checkpoint_file(path,
                                        [](CheckpointWriter& w) {
                                          w.write("u", std::vector<double>{9.0});
                                          throw RunError("solver state not serialisable");
                                        }),
                  RunError);
  CHECK_FALSE(std::filesystem::exists(path + ".tmp"));
  {
    H5File f = open_checkpoint(path);
    CHECK(CheckpointReader(f, "").doubles("u") == std::vector<double>{1.5, -2.5});
  }
  // An HDF5 file that is not a checkpoint is refused by name.
  {
    H5File f = H5File::create(dir / "other.h5");
    f.write("/u", std::vector<double>{1});
  }
  try {
    open_checkpoint(dir / "other.h5");
    FAIL("expected RunError");
  } catch (const RunError& e) {
    CHECK(std::string(e.what()).find("not a Peritherm checkpoint") != std::string::npos);
  }
  CHECK_THROWS_AS(open_checkpoint(dir / "absent.h5"), RunError);
}

TEST_CASE("write_text_atomic replaces a file in one step", "[io][text]") {
  TempDir dir("text");
  const std::string p = dir / "summary.yaml";
  write_text_atomic(p, "crack.type: straight\n");
  CHECK(io_test::slurp(p) == "crack.type: straight\n");
  write_text_atomic(p, "crack.type: oscillating\nwall_time: 1.5\n");
  CHECK(io_test::slurp(p) == "crack.type: oscillating\nwall_time: 1.5\n");
  CHECK_FALSE(std::filesystem::exists(p + ".tmp"));
  try {
    write_text_atomic(dir / "no/such/dir/s.yaml", "x");
    FAIL("expected RunError");
  } catch (const RunError& e) {
    CHECK(std::string(e.what()).find("s.yaml") != std::string::npos);
  }
}

TEST_CASE("CheckpointSaver writes in the background what the run held at save(), and reports a failed write",
          "[io][checkpoint]") {
  TempDir dir("ckpt_saver");
  const std::string path = dir / "run.checkpoint.h5";
  if (!hdf5_threadsafe()) WARN("this HDF5 is not thread-safe: CheckpointSaver writes in save() itself");
  std::vector<double> u(300000);  // 2.4 MB: the write outlasts save()'s return on most machines
  for (std::size_t i = 0; i < u.size(); ++i) u[i] = 0.5 * static_cast<double>(i);
  const std::vector<double> u0 = u;
  {
    CheckpointSaver s;
    CHECK(s.written_step() == -1);
    s.save(path, 7, true, [&](CheckpointWriter& w) {
      w.write("u", std::span<const double>(u));
      w.sub("solver").write("it", std::vector<std::int64_t>{42});
      w.write_string("deck", "a: 1\n");
    });
    // the run goes on at once and changes its state: the file still gets the state at save()
    for (double& x : u) x = -1;
    s.wait();
    CHECK(s.written_step() == 7);
    CHECK_FALSE(std::filesystem::exists(path + ".tmp"));
    {
      H5File f = open_checkpoint(path);
      CheckpointReader r(f, "");
      CHECK(r.doubles("u") == u0);
      CHECK(r.sub("solver").i64("it") == std::vector<std::int64_t>{42});
      CHECK(r.string("deck") == "a: 1\n");
    }
    // saves one after the other: each waits for the one before; the last one is on disk
    for (int k = 8; k <= 12; ++k)
      s.save(path, k, true, [&](CheckpointWriter& w) { w.write("k", std::vector<std::int64_t>{k}); });
    for (int i = 0; i < 2000 && s.poll(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    CHECK_FALSE(s.poll());
    CHECK(s.written_step() == 12);
    H5File f = open_checkpoint(path);
    CHECK(CheckpointReader(f, "").i64("k") == std::vector<std::int64_t>{12});
    CHECK_FALSE(CheckpointReader(f, "").has("u"));
  }
  // A write that fails (its folder is gone): a RunError naming the temporary from
  // wait(), nothing printed by HDF5 on the writer's thread, no .tmp, and the step
  // of the newest checkpoint on disk unchanged.
  {
    CheckpointSaver s;
    s.save(dir / "ck2.h5", 1, false, [](CheckpointWriter& w) { w.write("k", std::vector<std::int64_t>{1}); });
    CHECK(s.written_step() == 1);  // written in save() itself
    std::string msg;
    const std::string err = io_test::capture_stderr([&] {
      s.save(dir / "gone/ck.h5", 2, true, [](CheckpointWriter& w) { w.write("k", std::vector<std::int64_t>{2}); });
      try {
        s.wait();
      } catch (const RunError& e) {
        msg = e.what();
      }
    });
    CHECK(msg.find("gone/ck.h5.tmp") != std::string::npos);
    CHECK(err.empty());
    CHECK(s.written_step() == 1);
    CHECK_FALSE(std::filesystem::exists(dir / "gone"));
    s.wait();  // the error was taken: nothing more to wait for
    CHECK(s.written_step() == 1);
  }
  // The same failure from poll(), which the run calls after every step.
  {
    CheckpointSaver s;
    s.save(dir / "gone/ck.h5", 3, true, [](CheckpointWriter& w) { w.write("k", std::vector<std::int64_t>{3}); });
    bool thrown = false;
    try {
      for (int i = 0; i < 2000 && s.poll(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    } catch (const RunError&) {
      thrown = true;
    }
    CHECK(thrown);
    CHECK(s.written_step() == -1);
    // in the foreground the error comes out of save() itself
    CHECK_THROWS_AS(
        s.save(dir / "gone/ck.h5", 4, false, [](CheckpointWriter& w) { w.write("k", std::vector<std::int64_t>{4}); }),
        RunError);
    CHECK_FALSE(s.poll());
  }
}
