# tests/tests.mk - unit tests, integration tests against emulated devices,
# fuzz targets and benchmarks.
#
# tests/unit/test_*.c        -> $(BUILDDIR)/tests/test_*   (cmocka, in-memory)
# tests/integration/itest_*.c -> $(BUILDDIR)/tests/itest_* (cmocka, linked with
#                               umockdev's preload library: real device code
#                               paths against emulated devices)
# tests/integration/*.sh     -> shell tests printing PASS:/FAIL:/SKIP: lines
#                               (hostile_files.sh runs the files that
#                               tests/hostile/make-hostile.py generates)
# tests/fuzz/fuzz_NAME.c     -> $(BUILDDIR)/fuzz/fuzz_NAME, seeds in
#                               tests/fuzz/corpus/NAME/
# tests/bench/               -> bench-NAME targets writing $(BUILDDIR)/bench/NAME.json

TEST_PKGS  := cmocka qhull_r
ALL_LIBS   := $(LIBHOST) $(LIBFW) $(LIBEMU) $(LIBCOMMON) $(OIIO_OBJ)
ALL_LDLIBS := $(HOST_LIBS) $(FW_LIBS) $(EMU_LIBS) $(OIIO_LIBS) $(COMMON_LIBS) \
	$(call pkg_libs,$(TEST_PKGS)) $(LDLIBS)

UNIT_SRCS  := $(wildcard tests/unit/test_*.c)
ITEST_SRCS := $(wildcard tests/integration/itest_*.c)
TEST_HELPER_SRCS := $(wildcard tests/support/*.c)
TEST_HELPER_OBJS := $(call obj,$(TEST_HELPER_SRCS))
UNIT_PROGS  := $(patsubst tests/unit/%.c,$(BUILDDIR)/tests/%,$(UNIT_SRCS))
ITEST_PROGS := $(patsubst tests/integration/%.c,$(BUILDDIR)/tests/%,$(ITEST_SRCS))

$(call obj,$(ITEST_SRCS) $(TEST_HELPER_SRCS)): EXTRA_CFLAGS += $(EMU_CFLAGS)

$(BUILDDIR)/tests/test_%: $(OBJDIR)/tests/unit/test_%.o $(TEST_HELPER_OBJS) $(ALL_LIBS)
	@mkdir -p $(dir $@)
	$(if $(Q),@echo "  LD      $@")
	$(Q)$(CC) $(LDFLAGS) -o $@ $(link_inputs) $(ALL_LDLIBS)

$(BUILDDIR)/tests/itest_%: $(OBJDIR)/tests/integration/itest_%.o $(TEST_HELPER_OBJS) $(ALL_LIBS)
	@mkdir -p $(dir $@)
	$(if $(Q),@echo "  LD      $@")
	$(Q)$(CC) $(LDFLAGS) -o $@ $(filter %.o,$^) -Wl,--no-as-needed -lumockdev-preload -Wl,--as-needed \
		-Wl,--start-group $(filter %.a,$^) -Wl,--end-group $(ALL_LDLIBS)

TEST_PROGS   += $(UNIT_PROGS) $(ITEST_PROGS)
TEST_SCRIPTS += $(wildcard tests/integration/*.sh)

$(BUILDDIR)/fuzz/fuzz_%: $(OBJDIR)/tests/fuzz/fuzz_%.o $(ALL_LIBS)
	@mkdir -p $(dir $@)
	$(if $(Q),@echo "  LD      $@")
	$(Q)$(CXX) $(LDFLAGS) -fsanitize=fuzzer -o $@ $(link_inputs) $(ALL_LDLIBS)

FUZZERS += $(patsubst tests/fuzz/fuzz_%.c,%,$(wildcard tests/fuzz/fuzz_*.c))

include $(wildcard tests/bench/*.mk)

# tests/support/cutfs/: the power-cut file system (libfuse3) and the program
# whose saves it cuts: cutfs_writer with the product's atomic-file helper,
# cutfs_writer_skip with its test-only build that can skip one chosen fsync.
CUTFS_DIR  := tests/support/cutfs
CUTFS_HELPERS := $(BUILDDIR)/tests/cutfs $(BUILDDIR)/tests/cutfs_writer \
	$(BUILDDIR)/tests/cutfs_writer_skip
$(call obj,$(CUTFS_DIR)/cutfs.c): EXTRA_CFLAGS += $(call pkg_cflags,fuse3)
$(OBJDIR)/$(CUTFS_DIR)/atomic_file_skip.o: common/atomic_file.c
	@mkdir -p $(dir $@)
	$(if $(Q),@echo "  CC      $@")
	$(Q)$(CC) $(CPPFLAGS) $(CFLAGS) -DATOMIC_FILE_TEST_SKIP -c -o $@ $<

$(BUILDDIR)/tests/cutfs: $(call obj,$(CUTFS_DIR)/cutfs.c)
	@mkdir -p $(dir $@)
	$(if $(Q),@echo "  LD      $@")
	$(Q)$(CC) $(LDFLAGS) -o $@ $^ $(call pkg_libs,fuse3) $(LDLIBS)
$(BUILDDIR)/tests/cutfs_writer: $(call obj,$(CUTFS_DIR)/cutfs_writer.c tests/support/cutfs_scan.c) $(LIBFW) $(LIBCOMMON)
	@mkdir -p $(dir $@)
	$(if $(Q),@echo "  LD      $@")
	$(Q)$(CC) $(LDFLAGS) -o $@ $(link_inputs) $(FW_LIBS) $(COMMON_LIBS) $(LDLIBS)
$(BUILDDIR)/tests/cutfs_writer_skip: $(call obj,$(CUTFS_DIR)/cutfs_writer.c tests/support/cutfs_scan.c) \
		$(OBJDIR)/$(CUTFS_DIR)/atomic_file_skip.o $(LIBFW) $(LIBCOMMON)
	@mkdir -p $(dir $@)
	$(if $(Q),@echo "  LD      $@")
	$(Q)$(CC) $(LDFLAGS) -o $@ $(link_inputs) $(FW_LIBS) $(COMMON_LIBS) $(LDLIBS)
$(BUILDDIR)/tests/itest_cutfs: | $(CUTFS_HELPERS)
