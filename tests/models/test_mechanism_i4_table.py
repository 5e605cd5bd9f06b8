"""Table II of the 2005 paper (shared/papers/000_*.txt, lines 361-370), every parameter, a priori and identified."""
from legvision.models.mechanism_i4 import TABLE_II_A_PRIORI, TABLE_II_IDENTIFIED, I4Parameters

PAPER = {  # parameter: (a priori, identified), m
    "L": (1.0010, 1.0213), "H": (0.5000, 0.4985), "S": (0.1536, 0.1598), "S_prime": (0.1536, 0.1602),
    "q02": (1.5705, 1.5675), "q03": (1.2190, 1.2190), "q04": (2.8700, 2.7867),
}


def test_every_table_ii_parameter_is_the_papers():
    assert set(PAPER) == {f for f in I4Parameters.__dataclass_fields__}
    for name, (a_priori, identified) in PAPER.items():
        assert (getattr(TABLE_II_A_PRIORI, name), getattr(TABLE_II_IDENTIFIED, name)) == (a_priori, identified), name
