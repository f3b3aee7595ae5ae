/* The golden vectors the Rust golden image embeds, in the same order. */
    .section .rodata.golden, "a"
    .balign 4
    .global golden_asmc, golden_asmc_end, golden_smc, golden_smc_end
    .global golden_flight_asmc, golden_flight_asmc_end, golden_flight_smc, golden_flight_smc_end
golden_asmc:
    .incbin "paper_asmc.bin"
golden_asmc_end:
    .balign 4
golden_smc:
    .incbin "paper_smc.bin"
golden_smc_end:
    .balign 4
golden_flight_asmc:
    .incbin "flight_asmc.bin"
golden_flight_asmc_end:
    .balign 4
golden_flight_smc:
    .incbin "flight_smc.bin"
golden_flight_smc_end:
