/* The golden vectors the Rust golden image embeds, in the same order. */
    .section .rodata.golden, "a"
    .balign 4
    .global golden_asmc, golden_asmc_end, golden_smc, golden_smc_end
golden_asmc:
    .incbin "paper_asmc.bin"
golden_asmc_end:
    .balign 4
golden_smc:
    .incbin "paper_smc.bin"
golden_smc_end:
