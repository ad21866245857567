# tests/arm64.mk - the station's tests built for arm64 (make ARCH=arm64,
# included instead of the host, board and tests fragments) and run under
# qemu-aarch64 by tests/run-tests.sh: the unit tests of the firmware and of
# the common code it runs on, and the integration tests that need no
# emulated device; and bench-stitch. Linked against the firmware and common
# libraries only (the host side is not cross-built, see board/arm64.mk).

# Not test_transport: qemu-user 7.2 does not translate the TCGETS2/TCSETS2
# ioctls of custom serial rates (common/tty_baud.c), so its test_tty fails
# under qemu for qemu's sake.
ARM64_UNIT_TESTS := config config_paths logring motor pinmap profile stall state stitch \
	store timeline frame log msg sha256 scanmeta scanmeta_calib transfer link
ARM64_ITESTS     := link
# shell tests that run only scanstationd (through $$TEST_RUNNER)
ARM64_SCRIPTS    := tests/integration/scanstationd_cli.sh
ARM64_HELPER_OBJS := $(call obj,tests/support/tmpfile.c tests/support/pty_relay.c)
ARM64_LDLIBS     := $(FW_LIBS) $(COMMON_LIBS) $(call pkg_libs,cmocka) $(LDLIBS)

$(BUILDDIR)/tests/test_%: $(OBJDIR)/tests/unit/test_%.o $(ARM64_HELPER_OBJS) $(LIBFW) $(LIBCOMMON)
	@mkdir -p $(dir $@)
	$(if $(Q),@echo "  LD      $@")
	$(Q)$(CC) $(LDFLAGS) -o $@ $(link_inputs) $(ARM64_LDLIBS)

$(BUILDDIR)/tests/itest_%: $(OBJDIR)/tests/integration/itest_%.o $(ARM64_HELPER_OBJS) $(LIBFW) $(LIBCOMMON)
	@mkdir -p $(dir $@)
	$(if $(Q),@echo "  LD      $@")
	$(Q)$(CC) $(LDFLAGS) -o $@ $(link_inputs) $(ARM64_LDLIBS)

TEST_PROGS += $(patsubst %,$(BUILDDIR)/tests/test_%,$(ARM64_UNIT_TESTS)) \
	$(patsubst %,$(BUILDDIR)/tests/itest_%,$(ARM64_ITESTS))
TEST_SCRIPTS += $(ARM64_SCRIPTS)

include tests/bench/stitch.mk
