"""The two ways of turning an utterance into AU weights: di-viseme landmarks and Cohen-Massaro dominance."""
