"""UK-style place names: roads, landmark buildings, shops, green spaces and car parks.

Names are drawn without replacement from one :class:`NamePool` per dataset, so a name never
repeats across blocks (an unseen block really has unseen names).
"""

from __future__ import annotations

import numpy as np

ROAD_STEMS = (
    "Cliveden",
    "Teddington",
    "Alexander",
    "Regina",
    "Aldridge",
    "Walsall",
    "Hamstead",
    "Wellington",
    "Kingsbury",
    "Beeches",
    "Calthorpe",
    "Sandwell",
    "Oakwood",
    "Holly",
    "Birchfield",
    "Heathfield",
    "Grafton",
    "Linden",
    "Rookery",
    "Whitehouse",
    "Brookvale",
    "Marsh",
    "Stanway",
    "Thornhill",
    "Wychall",
    "Selly",
    "Edgbaston",
    "Harborne",
    "Moseley",
    "Sutton",
    "Erdington",
    "Bournville",
    "Kingsway",
    "Chester",
    "Trinity",
    "Victoria",
    "Albert",
    "Coleridge",
    "Milton",
    "Tennyson",
    "Ashfield",
    "Elmdon",
    "Fernley",
    "Glebe",
    "Hawthorn",
    "Ivy",
    "Juniper",
    "Larch",
    "Maple",
    "Newport",
    "Orchard",
    "Priory",
    "Queens",
    "Rectory",
    "Station",
    "Tudor",
    "Vicarage",
    "Warwick",
    "York",
    "Clarence",
    "Denmark",
    "Granville",
    "Hanover",
    "Lansdowne",
    "Montague",
    "Portland",
    "Richmond",
    "Stratford",
    "Barnabas",
    "Canterbury",
    "Durham",
    "Exeter",
    "Gloucester",
    "Hereford",
)
MAIN_SUFFIXES = ("Road", "Road", "Street", "Way", "Lane")
MINOR_SUFFIXES = ("Avenue", "Grove", "Drive", "Close", "Crescent", "Gardens", "Road", "Street", "Lane", "Place")

PLACES = (
    "Perry Barr",
    "Handsworth",
    "Aston",
    "Witton",
    "Lozells",
    "Kingstanding",
    "Great Barr",
    "Nechells",
    "Stechford",
    "Yardley",
    "Acocks Green",
    "Hall Green",
    "Kings Heath",
    "Northfield",
    "Longbridge",
    "Quinton",
    "Ladywood",
    "Sparkhill",
    "Small Heath",
    "Saltley",
    "Chesterton",
    "Newnham",
    "Trumpington",
    "Cherry Hinton",
    "Arbury",
    "Romsey",
    "Coleridge",
    "Castle",
    "Abbey",
    "Petersfield",
)
INSTITUTIONS = (
    "{place} Library",
    "{place} Medical Centre",
    "{place} Community Centre",
    "{place} Leisure Centre",
    "{place} Primary School",
    "{place} Academy",
    "{place} Fire Station",
    "{place} Health Centre",
    "{place} Methodist Church",
    "{place} Sports Hall",
    "{place} Job Centre",
    "{place} Police Station",
    "{place} Post Office",
    "{place} Baptist Church",
    "{place} Day Nursery",
)
STANDALONE_INSTITUTIONS = (
    "West Midlands Police Custody Suite",
    "National Probation Service",
    "Crown Court Annexe",
    "Birmingham City Council Depot",
    "Royal Mail Delivery Office",
    "DVLA Local Office",
    "St Mary's Church",
    "St John's Church",
    "St Barnabas Church",
    "Merton Hall",
    "Magistrates Court",
)
SHOPS = (
    "One Stop",
    "Tesco Express",
    "Co-op Food",
    "Spar",
    "Londis",
    "Greggs",
    "Costa Coffee",
    "Subway",
    "McDonald's",
    "Ladbrokes",
    "Boots Pharmacy",
    "Lloyds Pharmacy",
    "Golden Fry",
    "Premier Stores",
    "Iceland",
    "Aldi",
    "Lidl",
    "Screwfix",
    "Halfords",
    "Kwik Fit",
    "Crown Inn",
    "Red Lion",
    "White Swan",
    "Morrisons Daily",
    "Card Factory",
    "Poundland",
)
COMPANIES = (
    "NCF Distribution",
    "BMTR",
    "Johnsons Apparel Master",
    "Midland Steel Supplies",
    "Harrison Logistics",
    "Arden Freight",
    "Severn Trent Depot",
    "Calder Packaging",
    "Brindley Motors",
    "Fenton Timber",
    "Ashby Print Works",
    "Carver Wholesale",
    "Dudley Tyres",
    "Vale Bakery",
    "Kestrel Couriers",
)
PARKS = (
    "{stem} Park",
    "{stem} Gardens",
    "{stem} Recreation Ground",
    "{stem} Playing Fields",
    "{stem} Green",
)
CAR_PARKS = ("{place} Car Park", "{stem} Street Car Park", "{place} Retail Park Car Park", "{stem} Multi-Storey")


class NamePool:
    """Unique names for one dataset, drawn with the dataset's generator."""

    def __init__(self, rng: np.random.Generator) -> None:
        self._rng = rng
        self._used: set[str] = set()

    def _pick(self, options: list[str]) -> str:
        fresh = [o for o in options if o not in self._used]
        if not fresh:
            base = options[int(self._rng.integers(len(options)))]
            n = 2
            while f"{base} {n}" in self._used:
                n += 1
            fresh = [f"{base} {n}"]
        name = fresh[int(self._rng.integers(len(fresh)))]
        self._used.add(name)
        return name

    def road(self, main: bool) -> str:
        suffixes = MAIN_SUFFIXES if main else MINOR_SUFFIXES
        options = [f"{s} {x}" for s in ROAD_STEMS for x in suffixes]
        # Keep one name per stem: "Walsall Road" and "Walsall Grove" in one city would confuse people.
        stems = {n.split(" ")[0] for n in self._used}
        return self._pick([o for o in options if o.split(" ")[0] not in stems] or options)

    def institution(self) -> str:
        options = [t.format(place=p) for t in INSTITUTIONS for p in PLACES] + list(STANDALONE_INSTITUTIONS)
        return self._pick(options)

    def shop(self) -> str:
        return self._pick(list(SHOPS))

    def company(self) -> str:
        return self._pick(list(COMPANIES))

    def park(self) -> str:
        return self._pick([t.format(stem=s) for t in PARKS for s in ROAD_STEMS])

    def car_park(self) -> str:
        return self._pick([t.format(place=p, stem=s) for t in CAR_PARKS for p in PLACES[:8] for s in ROAD_STEMS[:8]])
