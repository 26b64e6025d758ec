# bench_detect times today's stripe detector against the one issue 16 started
# from, in the same run: src/detect/detect.c of DETECT_V0_REV, taken from git
# and compiled with its public symbols renamed (..._v0). Without the git
# history (a tarball) tools/bench/detect_v0_stub.c stands in and the bench
# says that the baseline is missing.
DETECT_V0_REV  := 3889d63
DETECT_V0_SYMS := lc_stripe_detector lc_stripe_detect lc_stripe_detect_once lc_stripe_opts_default \
                  lc_stripe_detector_create lc_stripe_detector_free lc_stripe_result_free

$(BUILD)/bench/detect_v0.c: tools/bench/detect_v0_stub.c
	@mkdir -p $(dir $@)
	@if git show $(DETECT_V0_REV):src/detect/detect.c >$@.tmp 2>/dev/null; then \
	  echo 'int lc_detect_v0_available(void) { return 1; }' >>$@.tmp; \
	else cp tools/bench/detect_v0_stub.c $@.tmp; echo "bench_detect: no git history: no baseline detector"; fi
	@mv $@.tmp $@

$(BUILD)/obj/bench/detect_v0.o: $(BUILD)/bench/detect_v0.c
	@mkdir -p $(dir $@)
	$(CC) $(CPPFLAGS) $(filter-out -MMD -MP,$(CFLAGS)) $(foreach s,$(DETECT_V0_SYMS),-D$(s)=$(s)_v0) -c $< -o $@

$(BUILD)/bench/bench_detect: $(BUILD)/obj/bench/detect_v0.o
