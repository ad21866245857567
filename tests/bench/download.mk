# tests/bench/download.mk - bench-download: a 100 MB scan download (link +
# transfer layers) over the emulated USB path (libusb <-> umockdev) and over a
# pty, beside raw bytes over the same paths in the same run, and a 1.5 MB
# scan over a relay paced to 921600 baud, clean and with 1e-3 byte loss
# (goodput as a fraction of the line's raw rate); writes
# $(BUILDDIR)/bench/download.json.

BENCHES += download
BENCH_DOWNLOAD := $(BUILDDIR)/bench/bench_download
BENCH_PROGS += $(BENCH_DOWNLOAD)

$(call obj,tests/bench/bench_download.c): EXTRA_CFLAGS += $(EMU_CFLAGS)

$(BENCH_DOWNLOAD): $(call obj,tests/bench/bench_download.c) $(TEST_HELPER_OBJS) $(ALL_LIBS)
	@mkdir -p $(dir $@)
	$(if $(Q),@echo "  LD      $@")
	$(Q)$(CC) $(LDFLAGS) -o $@ $(filter %.o,$^) -Wl,--no-as-needed -lumockdev-preload -Wl,--as-needed \
		-Wl,--start-group $(filter %.a,$^) -Wl,--end-group $(ALL_LDLIBS)

.PHONY: bench-download
## bench-download: 100 MB download over emulated USB and a pty vs raw bytes, plaintext and encrypted (paired links), 1.5 MB over a 921600-baud line clean, clean encrypted and lossy -> $(BUILDDIR)/bench/download.json
bench-download: $(BENCH_DOWNLOAD)
	@mkdir -p $(BUILDDIR)/bench
	$(Q)$(BENCH_DOWNLOAD) $(BUILDDIR)/bench/download.json
