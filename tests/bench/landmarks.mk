# tests/bench/landmarks.mk - `make bench-landmarks`: the automatic landmark
# detectors (MediaPipe, the default; dlib beside it) against the fit's truth
# harness on emulated subjects wearing face photos -> $(BUILDDIR)/bench/landmarks.json.

BENCHES += landmarks

$(BUILDDIR)/bench/bench_landmarks: $(OBJDIR)/tests/bench/bench_landmarks.o $(ALL_LIBS)
	@mkdir -p $(dir $@)
	$(if $(Q),@echo "  LD      $@")
	$(Q)$(CC) $(LDFLAGS) -o $@ $(link_inputs) $(ALL_LDLIBS)

## bench-landmarks: MediaPipe and dlib landmarks on 8+ emulated subjects with known truth -> $(BUILDDIR)/bench/landmarks.json
bench-landmarks: $(BUILDDIR)/bench/bench_landmarks $(FIT_TOOLS) $(BUILDDIR)/scanfit
	@mkdir -p $(BUILDDIR)/bench
	$(Q)BUILDDIR=$(abspath $(BUILDDIR)) SHARED_DIR=$(SHARED_DIR) /usr/bin/python3 tests/bench/landmarks_bench.py
